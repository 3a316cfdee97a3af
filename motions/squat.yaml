# Squatting down while the right leg steps forward, then rising and bringing the foot back (section 5.2,
# fig. 7).
plugin: squat
robot: h5
params:
  step_length: 0.2            # m, the right foot steps this far forward
  step_width: 0.18            # m
  step_height: 0.04           # m
  depth: 0.18                 # m, the torso goes this much down
  shift_time: 0.5             # s, each weight shift
  swing_time: 1.0             # s, each swing of the right foot
  hold_time: 1.0              # s, at the bottom
  return_foot: true
generator: {gain: 0.5, tol_mm: 1.0}
controller:
  # python scripts/tune_controller.py --controller dcm --motion squat --trials 8 --episodes 3 --jobs 2  (tuning seeds 10000-10002: score 19.7, defaults 21.8)
  dcm: {k_p: 5.784, k_i: 0.4104, k_zmp: 1.31, leak_rad_s: 1.091, force_gain: 0.00008314}
  # python scripts/tune_controller.py --controller torso_compliance --motion squat --trials 8 --episodes 3 --jobs 2  (tuning seeds 10000-10002: score 23.4, defaults 25.5)
  torso_compliance: {k_zmp: 1.208, k_p: 1.076, k_d: 0.0568, leak_rad_s: 7.479, leak_damping: 0.6066}
