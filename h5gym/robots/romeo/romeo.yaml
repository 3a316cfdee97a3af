# Romeo (Aldebaran / SoftBank) from the example-robot-data package (`make setup-robots`), the model
# without fingers (romeo_small.urdf). Its legs meet the closed form's assumptions; its arms (7 DOF)
# are not limbs here, they keep the standing angles (the package's half-sitting arms).
# The soles are frames added here at the bottom of the foot's collision mesh (z = -0.0675 m in the
# ankle-roll link, 0.9 mm above the URDF's own l_sole); the patch covers x in [-0.073, 0.121] m and
# the inner 0.10 m of the foot's width. docs/robots.md explains each field.
name: romeo
urdf: package://example-robot-data/robots/romeo_description/urdf/romeo_small.urdf
package_dirs: [dist:example-robot-data/cmeel.prefix/share]
frames:
  l_foot_sole: {parent: l_ankle, xyz: [0.0, 0.0065, -0.06752]}
  r_foot_sole: {parent: r_ankle, xyz: [0.0, -0.0065, -0.06752]}
torso: body
limbs:
  left_leg:
    joints: [LHipYaw, LHipRoll, LHipPitch, LKneePitch, LAnklePitch, LAnkleRoll]
    end_effector: l_foot_sole
    bend: 1
  right_leg:
    joints: [RHipYaw, RHipRoll, RHipPitch, RKneePitch, RAnklePitch, RAnkleRoll]
    end_effector: r_foot_sole
    bend: 1
contacts:
  l_foot_sole: {size: [0.14, 0.10]}
  r_foot_sole: {size: [0.14, 0.10]}
standing:
  torso_height: 0.845
  joints:
    LHipPitch: -0.3
    LKneePitch: 0.6
    LAnklePitch: -0.3
    RHipPitch: -0.3
    RKneePitch: 0.6
    RAnklePitch: -0.3
    LShoulderPitch: 1.5
    LShoulderYaw: 0.6
    LElbowRoll: -0.5
    LElbowYaw: -1.05
    LWristRoll: -0.4
    LWristYaw: -0.3
    LWristPitch: -0.2
    RShoulderPitch: 1.5
    RShoulderYaw: -0.6
    RElbowRoll: 0.5
    RElbowYaw: 1.05
    RWristRoll: -0.4
    RWristYaw: -0.3
    RWristPitch: -0.2
