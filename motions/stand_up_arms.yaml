# Standing up from a seat, pushing with both hands on it (section 5.3, fig. 11). Starts with the body
# carried by feet and hands, the pelvis just off the seat; the seat is the plugin's default scene.
plugin: stand_up_arms
robot: h5
params:
  seat_height: 0.40           # m, seat top
  feet_forward: 0.30          # m, sole centres ahead of the hip joints
  palm_forward: 0.12          # m, palms on the seat ahead of the hip joints
  sit_pitch: 0.3              # rad, torso pitch at the start
  push_pitch: 0.8             # rad, torso pitch when the COG is over the feet
  push_time: 1.2              # s
  turn_time: 0.4              # s, support plane turning from the slanted plane to the floor
  lift_time: 0.8              # s, hands leaving the seat
  rise_time: 1.5              # s
generator: {gain: 0.5, tol_mm: 1.0}
