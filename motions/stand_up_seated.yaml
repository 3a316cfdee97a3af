# Standing up with the arms from sitting (section 5.3, fig. 11): seated on the thighs' seat patches
# (robot h5_seated), the hands placed on the seat, the weight shifted onto hands and feet, the pelvis
# lifted off, then the rise to standing. The seat is the plugin's default scene.
plugin: stand_up_seated
robot: h5_seated
params:
  seat_height: 0.32           # m, seat top (thighs level, feet drawn back under the knees)
  sit_pitch: 0.1              # rad, torso pitch seated
  lean_pitch: 0.2             # rad, torso pitch when the hands take the weight
  push_pitch: 0.8             # rad, torso pitch when the COG is over the feet
  lean_time: 3.0              # s, torso leaning forward, hands coming down onto the seat
  shift_time: 1.0             # s, weight from the seat to the hands
  push_time: 1.2              # s
  turn_time: 0.4              # s, support plane turning from the slanted plane to the floor
  rise_time: 1.5              # s
generator: {gain: 0.5, tol_mm: 1.0}
