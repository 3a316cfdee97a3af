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
