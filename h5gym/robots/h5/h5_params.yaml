# Parameters of the humanoid H5 (Kagami et al.): 1.30 m from sole to head top with every joint at
# zero, 33 kg, 30 DOF. Legs are heavy (13 kg, 39 % of the mass), as on the real robot.
# `python scripts/build_robot.py h5gym/robots/h5/h5_params.yaml` writes h5.urdf and h5.yaml from it.
# Lengths m, masses kg, angles rad, velocities rad/s, torques N·m. Frames: x forward, y left, z up.
name: h5
torso: {kind: box, mass: 14.0, size: [0.18, 0.30, 0.44], center: [0.0, 0.0, 0.14]}
leg:
  root_offset: [0.0, 0.09, -0.10]      # hip joint centre in the torso frame (left leg)
  upper_length: 0.30                    # thigh, hip to knee
  lower_length: 0.30                    # shank, knee to ankle
  end_offset: [0.02, 0.0, -0.08]        # sole centre in the ankle-roll link frame
  bend: 1
  contact_size: [0.22, 0.13]            # sole rectangle
  links:
    - {kind: cylinder, mass: 0.4, size: [0.08, 0.08, 0.06], center: [0.0, 0.0, 0.04]}
    - {kind: box, mass: 0.4, size: [0.08, 0.08, 0.06], center: [0.0, 0.0, 0.0]}
    - {kind: cylinder, mass: 2.6, size: [0.10, 0.10, 0.26], center: [0.0, 0.0, -0.15]}
    - {kind: cylinder, mass: 1.9, size: [0.09, 0.09, 0.26], center: [0.0, 0.0, -0.15]}
    - {kind: box, mass: 0.2, size: [0.05, 0.06, 0.04], center: [0.0, 0.0, 0.0]}
    - {kind: box, mass: 1.0, size: [0.22, 0.13, 0.03], center: [0.02, 0.0, -0.065]}
  limits:
    - {lower: -0.8, upper: 0.8, velocity: 6.0, effort: 60.0}
    - {lower: -0.5, upper: 0.7, velocity: 6.0, effort: 100.0}
    - {lower: -2.3, upper: 0.9, velocity: 6.0, effort: 120.0}
    - {lower: 0.0, upper: 2.6, velocity: 6.0, effort: 150.0}
    - {lower: -1.3, upper: 1.0, velocity: 6.0, effort: 100.0}
    - {lower: -0.6, upper: 0.6, velocity: 6.0, effort: 60.0}
arm:
  root_offset: [0.0, 0.19, 0.30]       # shoulder joint centre in the torso frame (left arm)
  upper_length: 0.20
  lower_length: 0.20
  end_offset: [0.0, 0.0, -0.08]         # palm centre in the wrist-roll link frame
  bend: -1
  contact_size: [0.08, 0.06]            # palm rectangle
  links:
    - {kind: cylinder, mass: 0.15, size: [0.06, 0.06, 0.04], center: [0.0, 0.0, 0.0]}
    - {kind: box, mass: 0.15, size: [0.06, 0.06, 0.05], center: [0.0, 0.0, 0.0]}
    - {kind: cylinder, mass: 0.7, size: [0.07, 0.07, 0.16], center: [0.0, 0.0, -0.10]}
    - {kind: cylinder, mass: 0.6, size: [0.06, 0.06, 0.16], center: [0.0, 0.0, -0.10]}
    - {kind: box, mass: 0.1, size: [0.04, 0.04, 0.03], center: [0.0, 0.0, 0.0]}
    - {kind: box, mass: 0.25, size: [0.08, 0.03, 0.08], center: [0.0, 0.0, -0.04]}
  limits:
    - {lower: -1.6, upper: 1.6, velocity: 6.0, effort: 30.0}
    - {lower: -0.3, upper: 1.8, velocity: 6.0, effort: 30.0}
    - {lower: -3.0, upper: 1.5, velocity: 6.0, effort: 30.0}
    - {lower: -2.5, upper: 0.0, velocity: 6.0, effort: 30.0}
    - {lower: -1.6, upper: 1.6, velocity: 6.0, effort: 15.0}
    - {lower: -1.2, upper: 1.2, velocity: 6.0, effort: 15.0}
hand: {kind: box, mass: 0.05, size: [0.02, 0.02, 0.06], center: [0.0, 0.0, -0.03]}
hand_joint_offset: [0.05, 0.0, -0.01]   # finger at the front of the hand, clear of the palm
hand_joint: {lower: 0.0, upper: 0.8, velocity: 4.0, effort: 5.0}
neck_offset: [0.0, 0.0, 0.37]
neck_pitch_offset: [0.0, 0.0, 0.03]
neck_link: {kind: cylinder, mass: 0.2, size: [0.05, 0.05, 0.03], center: [0.0, 0.0, 0.015]}
head: {kind: box, mass: 1.7, size: [0.14, 0.12, 0.12], center: [0.0, 0.0, 0.06]}
neck_limits:
  - {lower: -1.2, upper: 1.2, velocity: 4.0, effort: 8.0}
  - {lower: -0.6, upper: 0.8, velocity: 4.0, effort: 8.0}
eye: {kind: cylinder, mass: 0.05, size: [0.03, 0.03, 0.02], center: [0.0, 0.0, 0.0]}
eye_offset: [0.06, 0.03, 0.07]
eye_limit: {lower: -0.5, upper: 0.5, velocity: 4.0, effort: 1.0}
standing_knee_rad: 0.8
seat_patch: [0.06, 0.04]              # under each thigh from its top: h5_seated.yaml (seated motions)
