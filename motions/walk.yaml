# Straight walking on flat ground (Kagami et al., section 5.1): six steps of 0.15 m, then a closing step.
plugin: walk
robot: h5
params: {steps: 6, step_length: 0.15, step_width: 0.18, step_time: 1.0, step_height: 0.04, double_support_ratio: 0.2}
generator: {gain: 0.5, tol_mm: 1.0}
