# Romeo walking straight on flat ground: six steps of 0.08 m (the walk plugin), soles under the hips.
# Needs the example-robot-data package: make setup-robots.
plugin: walk
robot: romeo
params: {steps: 6, step_length: 0.08, step_width: 0.205, step_time: 1.0, step_height: 0.03, double_support_ratio: 0.2}
generator: {gain: 0.5, tol_mm: 1.0}
