# Straight walking on flat ground (Kagami et al., section 5.1): six steps of 0.15 m, then a closing step.
plugin: walk
robot: h5
params: {steps: 6, step_length: 0.15, step_width: 0.18, step_time: 1.0, step_height: 0.04, double_support_ratio: 0.2}
generator: {gain: 0.5, tol_mm: 1.0}
controller:
  # python scripts/tune_controller.py --controller torso_compliance --motion walk --trials 12 --episodes 4 --jobs 2  (tuning seeds 10000-10003: score 30.7, defaults 39.5)
  torso_compliance: {k_zmp: 1.465, k_p: 0.8897, k_d: 0.0125, leak_rad_s: 6.025, leak_damping: 1.375}
