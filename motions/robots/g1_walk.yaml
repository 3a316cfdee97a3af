# Unitree G1 walking straight on flat ground: six steps of 0.10 m (the walk plugin), soles under the hips.
# Needs the example-robot-data package: make setup-robots.
plugin: walk
robot: g1
params: {steps: 6, step_length: 0.10, step_width: 0.20, step_time: 1.0, step_height: 0.03, double_support_ratio: 0.2}
generator: {gain: 0.5, tol_mm: 1.0}
