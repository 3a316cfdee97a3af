# Unitree G1 (29 DOF, rev 1.0) from the example-robot-data package (`make setup-robots`).
# Its hips are pitch-roll-yaw with offsets between the axes: the legs use the numeric IK.
# The soles are frames added here: the four collision spheres of each foot (radius 5 mm at
# z = -0.03 m in the ankle-roll link) touch the floor 0.035 m below the ankle, between x = -0.05 and
# 0.12 m and within |y| <= 0.025 m (the patch below). docs/robots.md explains each field.
name: g1
urdf: package://example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf
package_dirs: [dist:example-robot-data/cmeel.prefix/share]
frames:
  l_sole: {parent: left_ankle_roll_link, xyz: [0.035, 0.0, -0.035]}
  r_sole: {parent: right_ankle_roll_link, xyz: [0.035, 0.0, -0.035]}
servo_hz: 4000          # the ankles' light links need a 0.25 ms servo loop for the stiffness their effort limits call for
torso: pelvis
limbs:
  left_leg:
    joints: [left_hip_pitch_joint, left_hip_roll_joint, left_hip_yaw_joint, left_knee_joint,
             left_ankle_pitch_joint, left_ankle_roll_joint]
    end_effector: l_sole
    bend: 1
  right_leg:
    joints: [right_hip_pitch_joint, right_hip_roll_joint, right_hip_yaw_joint, right_knee_joint,
             right_ankle_pitch_joint, right_ankle_roll_joint]
    end_effector: r_sole
    bend: 1
contacts:
  l_sole: {size: [0.17, 0.05]}
  r_sole: {size: [0.17, 0.05]}
standing:
  torso_height: 0.72
  joints:
    left_hip_pitch_joint: -0.39
    left_knee_joint: 0.95
    left_ankle_pitch_joint: -0.57
    right_hip_pitch_joint: -0.39
    right_knee_joint: 0.95
    right_ankle_pitch_joint: -0.57
    left_shoulder_roll_joint: 0.2
    right_shoulder_roll_joint: -0.2
    left_elbow_joint: 0.6
    right_elbow_joint: 0.6
