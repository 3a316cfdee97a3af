<?xml version="1.0"?>
<robot name="h5">
  <link name="torso">
    <inertial><origin xyz="0 0 0.14" rpy="0 0 0"/><mass value="14"/><inertia ixx="0.330866667" ixy="0" ixz="0" iyy="0.263666667" iyz="0" izz="0.1428"/></inertial>
    <visual><origin xyz="0 0 0.14"/><geometry><box size="0.18 0.3 0.44"/></geometry></visual>
    <collision><origin xyz="0 0 0.14"/><geometry><box size="0.18 0.3 0.44"/></geometry></collision>
  </link>
  <link name="l_leg1_link">
    <inertial><origin xyz="0 0 0.04" rpy="0 0 0"/><mass value="0.4"/><inertia ixx="0.00028" ixy="0" ixz="0" iyy="0.00028" iyz="0" izz="0.00032"/></inertial>
    <visual><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.04" length="0.06"/></geometry></visual>
    <collision><origin xyz="0 0 0.04"/><geometry><cylinder radius="0.04" length="0.06"/></geometry></collision>
  </link>
  <joint name="l_hip_yaw" type="revolute">
    <parent link="torso"/><child link="l_leg1_link"/>
    <origin xyz="0 0.09 -0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" velocity="6" effort="60"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_leg2_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.4"/><inertia ixx="0.000333333333" ixy="0" ixz="0" iyy="0.000333333333" iyz="0" izz="0.000426666667"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.08 0.08 0.06"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.08 0.08 0.06"/></geometry></collision>
  </link>
  <joint name="l_hip_roll" type="revolute">
    <parent link="l_leg1_link"/><child link="l_leg2_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.5" upper="0.7" velocity="6" effort="100"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_leg3_link">
    <inertial><origin xyz="0 0 -0.15" rpy="0 0 0"/><mass value="2.6"/><inertia ixx="0.0162716667" ixy="0" ixz="0" iyy="0.0162716667" iyz="0" izz="0.00325"/></inertial>
    <visual><origin xyz="0 0 -0.15"/><geometry><cylinder radius="0.05" length="0.26"/></geometry></visual>
    <collision><origin xyz="0 0 -0.15"/><geometry><cylinder radius="0.05" length="0.26"/></geometry></collision>
  </link>
  <joint name="l_hip_pitch" type="revolute">
    <parent link="l_leg2_link"/><child link="l_leg3_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.3" upper="0.9" velocity="6" effort="120"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_leg4_link">
    <inertial><origin xyz="0 0 -0.15" rpy="0 0 0"/><mass value="1.9"/><inertia ixx="0.0116652083" ixy="0" ixz="0" iyy="0.0116652083" iyz="0" izz="0.00192375"/></inertial>
    <visual><origin xyz="0 0 -0.15"/><geometry><cylinder radius="0.045" length="0.26"/></geometry></visual>
    <collision><origin xyz="0 0 -0.15"/><geometry><cylinder radius="0.045" length="0.26"/></geometry></collision>
  </link>
  <joint name="l_knee_pitch" type="revolute">
    <parent link="l_leg3_link"/><child link="l_leg4_link"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.6" velocity="6" effort="150"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_leg5_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="8.66666667e-05" ixy="0" ixz="0" iyy="6.83333333e-05" iyz="0" izz="0.000101666667"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.05 0.06 0.04"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.05 0.06 0.04"/></geometry></collision>
  </link>
  <joint name="l_ankle_pitch" type="revolute">
    <parent link="l_leg4_link"/><child link="l_leg5_link"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.3" upper="1" velocity="6" effort="100"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_leg6_link">
    <inertial><origin xyz="0.02 0 -0.065" rpy="0 0 0"/><mass value="1"/><inertia ixx="0.00148333333" ixy="0" ixz="0" iyy="0.00410833333" iyz="0" izz="0.00544166667"/></inertial>
    <visual><origin xyz="0.02 0 -0.065"/><geometry><box size="0.22 0.13 0.03"/></geometry></visual>
    <collision><origin xyz="0.02 0 -0.065"/><geometry><box size="0.22 0.13 0.03"/></geometry></collision>
  </link>
  <joint name="l_ankle_roll" type="revolute">
    <parent link="l_leg5_link"/><child link="l_leg6_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" velocity="6" effort="60"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_sole">
    <inertial><origin xyz="0 0 0"/><mass value="1e-06"/><inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial>
  </link>
  <joint name="l_sole_fixed" type="fixed">
    <parent link="l_leg6_link"/><child link="l_sole"/>
    <origin xyz="0.02 0 -0.08" rpy="0 0 0"/>
  </joint>
  <link name="r_leg1_link">
    <inertial><origin xyz="0 -0 0.04" rpy="0 0 0"/><mass value="0.4"/><inertia ixx="0.00028" ixy="0" ixz="0" iyy="0.00028" iyz="0" izz="0.00032"/></inertial>
    <visual><origin xyz="0 -0 0.04"/><geometry><cylinder radius="0.04" length="0.06"/></geometry></visual>
    <collision><origin xyz="0 -0 0.04"/><geometry><cylinder radius="0.04" length="0.06"/></geometry></collision>
  </link>
  <joint name="r_hip_yaw" type="revolute">
    <parent link="torso"/><child link="r_leg1_link"/>
    <origin xyz="0 -0.09 -0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8" upper="0.8" velocity="6" effort="60"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_leg2_link">
    <inertial><origin xyz="0 -0 0" rpy="0 0 0"/><mass value="0.4"/><inertia ixx="0.000333333333" ixy="0" ixz="0" iyy="0.000333333333" iyz="0" izz="0.000426666667"/></inertial>
    <visual><origin xyz="0 -0 0"/><geometry><box size="0.08 0.08 0.06"/></geometry></visual>
    <collision><origin xyz="0 -0 0"/><geometry><box size="0.08 0.08 0.06"/></geometry></collision>
  </link>
  <joint name="r_hip_roll" type="revolute">
    <parent link="r_leg1_link"/><child link="r_leg2_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.7" upper="0.5" velocity="6" effort="100"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_leg3_link">
    <inertial><origin xyz="0 -0 -0.15" rpy="0 0 0"/><mass value="2.6"/><inertia ixx="0.0162716667" ixy="0" ixz="0" iyy="0.0162716667" iyz="0" izz="0.00325"/></inertial>
    <visual><origin xyz="0 -0 -0.15"/><geometry><cylinder radius="0.05" length="0.26"/></geometry></visual>
    <collision><origin xyz="0 -0 -0.15"/><geometry><cylinder radius="0.05" length="0.26"/></geometry></collision>
  </link>
  <joint name="r_hip_pitch" type="revolute">
    <parent link="r_leg2_link"/><child link="r_leg3_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.3" upper="0.9" velocity="6" effort="120"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_leg4_link">
    <inertial><origin xyz="0 -0 -0.15" rpy="0 0 0"/><mass value="1.9"/><inertia ixx="0.0116652083" ixy="0" ixz="0" iyy="0.0116652083" iyz="0" izz="0.00192375"/></inertial>
    <visual><origin xyz="0 -0 -0.15"/><geometry><cylinder radius="0.045" length="0.26"/></geometry></visual>
    <collision><origin xyz="0 -0 -0.15"/><geometry><cylinder radius="0.045" length="0.26"/></geometry></collision>
  </link>
  <joint name="r_knee_pitch" type="revolute">
    <parent link="r_leg3_link"/><child link="r_leg4_link"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="2.6" velocity="6" effort="150"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_leg5_link">
    <inertial><origin xyz="0 -0 0" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="8.66666667e-05" ixy="0" ixz="0" iyy="6.83333333e-05" iyz="0" izz="0.000101666667"/></inertial>
    <visual><origin xyz="0 -0 0"/><geometry><box size="0.05 0.06 0.04"/></geometry></visual>
    <collision><origin xyz="0 -0 0"/><geometry><box size="0.05 0.06 0.04"/></geometry></collision>
  </link>
  <joint name="r_ankle_pitch" type="revolute">
    <parent link="r_leg4_link"/><child link="r_leg5_link"/>
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.3" upper="1" velocity="6" effort="100"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_leg6_link">
    <inertial><origin xyz="0.02 -0 -0.065" rpy="0 0 0"/><mass value="1"/><inertia ixx="0.00148333333" ixy="0" ixz="0" iyy="0.00410833333" iyz="0" izz="0.00544166667"/></inertial>
    <visual><origin xyz="0.02 -0 -0.065"/><geometry><box size="0.22 0.13 0.03"/></geometry></visual>
    <collision><origin xyz="0.02 -0 -0.065"/><geometry><box size="0.22 0.13 0.03"/></geometry></collision>
  </link>
  <joint name="r_ankle_roll" type="revolute">
    <parent link="r_leg5_link"/><child link="r_leg6_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" velocity="6" effort="60"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_sole">
    <inertial><origin xyz="0 0 0"/><mass value="1e-06"/><inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial>
  </link>
  <joint name="r_sole_fixed" type="fixed">
    <parent link="r_leg6_link"/><child link="r_sole"/>
    <origin xyz="0.02 -0 -0.08" rpy="0 0 0"/>
  </joint>
  <link name="l_arm1_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.15"/><inertia ixx="5.375e-05" ixy="0" ixz="0" iyy="5.375e-05" iyz="0" izz="6.75e-05"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><cylinder radius="0.03" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><cylinder radius="0.03" length="0.04"/></geometry></collision>
  </link>
  <joint name="l_shoulder_yaw" type="revolute">
    <parent link="torso"/><child link="l_arm1_link"/>
    <origin xyz="0 0.19 0.3" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" velocity="6" effort="30"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_arm2_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.15"/><inertia ixx="7.625e-05" ixy="0" ixz="0" iyy="7.625e-05" iyz="0" izz="9e-05"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.06 0.06 0.05"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.06 0.06 0.05"/></geometry></collision>
  </link>
  <joint name="l_shoulder_roll" type="revolute">
    <parent link="l_arm1_link"/><child link="l_arm2_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="1.8" velocity="6" effort="30"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_arm3_link">
    <inertial><origin xyz="0 0 -0.1" rpy="0 0 0"/><mass value="0.7"/><inertia ixx="0.00170770833" ixy="0" ixz="0" iyy="0.00170770833" iyz="0" izz="0.00042875"/></inertial>
    <visual><origin xyz="0 0 -0.1"/><geometry><cylinder radius="0.035" length="0.16"/></geometry></visual>
    <collision><origin xyz="0 0 -0.1"/><geometry><cylinder radius="0.035" length="0.16"/></geometry></collision>
  </link>
  <joint name="l_shoulder_pitch" type="revolute">
    <parent link="l_arm2_link"/><child link="l_arm3_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="1.5" velocity="6" effort="30"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_arm4_link">
    <inertial><origin xyz="0 0 -0.1" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.001415" ixy="0" ixz="0" iyy="0.001415" iyz="0" izz="0.00027"/></inertial>
    <visual><origin xyz="0 0 -0.1"/><geometry><cylinder radius="0.03" length="0.16"/></geometry></visual>
    <collision><origin xyz="0 0 -0.1"/><geometry><cylinder radius="0.03" length="0.16"/></geometry></collision>
  </link>
  <joint name="l_elbow_pitch" type="revolute">
    <parent link="l_arm3_link"/><child link="l_arm4_link"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0" velocity="6" effort="30"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_arm5_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="2.08333333e-05" ixy="0" ixz="0" iyy="2.08333333e-05" iyz="0" izz="2.66666667e-05"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.04 0.04 0.03"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.04 0.04 0.03"/></geometry></collision>
  </link>
  <joint name="l_wrist_pitch" type="revolute">
    <parent link="l_arm4_link"/><child link="l_arm5_link"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" velocity="6" effort="15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_arm6_link">
    <inertial><origin xyz="0 0 -0.04" rpy="0 0 0"/><mass value="0.25"/><inertia ixx="0.000152083333" ixy="0" ixz="0" iyy="0.000266666667" iyz="0" izz="0.000152083333"/></inertial>
    <visual><origin xyz="0 0 -0.04"/><geometry><box size="0.08 0.03 0.08"/></geometry></visual>
    <collision><origin xyz="0 0 -0.04"/><geometry><box size="0.08 0.03 0.08"/></geometry></collision>
  </link>
  <joint name="l_wrist_roll" type="revolute">
    <parent link="l_arm5_link"/><child link="l_arm6_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2" upper="1.2" velocity="6" effort="15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_palm">
    <inertial><origin xyz="0 0 0"/><mass value="1e-06"/><inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial>
  </link>
  <joint name="l_palm_fixed" type="fixed">
    <parent link="l_arm6_link"/><child link="l_palm"/>
    <origin xyz="0 0 -0.08" rpy="0 0 0"/>
  </joint>
  <link name="l_finger_link">
    <inertial><origin xyz="0 0 -0.03" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="1.66666667e-05" ixy="0" ixz="0" iyy="1.66666667e-05" iyz="0" izz="3.33333333e-06"/></inertial>
    <visual><origin xyz="0 0 -0.03"/><geometry><box size="0.02 0.02 0.06"/></geometry></visual>
    <collision><origin xyz="0 0 -0.03"/><geometry><box size="0.02 0.02 0.06"/></geometry></collision>
  </link>
  <joint name="l_gripper" type="revolute">
    <parent link="l_arm6_link"/><child link="l_finger_link"/>
    <origin xyz="0.05 0 -0.01" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.8" velocity="4" effort="5"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_arm1_link">
    <inertial><origin xyz="0 -0 0" rpy="0 0 0"/><mass value="0.15"/><inertia ixx="5.375e-05" ixy="0" ixz="0" iyy="5.375e-05" iyz="0" izz="6.75e-05"/></inertial>
    <visual><origin xyz="0 -0 0"/><geometry><cylinder radius="0.03" length="0.04"/></geometry></visual>
    <collision><origin xyz="0 -0 0"/><geometry><cylinder radius="0.03" length="0.04"/></geometry></collision>
  </link>
  <joint name="r_shoulder_yaw" type="revolute">
    <parent link="torso"/><child link="r_arm1_link"/>
    <origin xyz="0 -0.19 0.3" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" velocity="6" effort="30"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_arm2_link">
    <inertial><origin xyz="0 -0 0" rpy="0 0 0"/><mass value="0.15"/><inertia ixx="7.625e-05" ixy="0" ixz="0" iyy="7.625e-05" iyz="0" izz="9e-05"/></inertial>
    <visual><origin xyz="0 -0 0"/><geometry><box size="0.06 0.06 0.05"/></geometry></visual>
    <collision><origin xyz="0 -0 0"/><geometry><box size="0.06 0.06 0.05"/></geometry></collision>
  </link>
  <joint name="r_shoulder_roll" type="revolute">
    <parent link="r_arm1_link"/><child link="r_arm2_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.8" upper="0.3" velocity="6" effort="30"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_arm3_link">
    <inertial><origin xyz="0 -0 -0.1" rpy="0 0 0"/><mass value="0.7"/><inertia ixx="0.00170770833" ixy="0" ixz="0" iyy="0.00170770833" iyz="0" izz="0.00042875"/></inertial>
    <visual><origin xyz="0 -0 -0.1"/><geometry><cylinder radius="0.035" length="0.16"/></geometry></visual>
    <collision><origin xyz="0 -0 -0.1"/><geometry><cylinder radius="0.035" length="0.16"/></geometry></collision>
  </link>
  <joint name="r_shoulder_pitch" type="revolute">
    <parent link="r_arm2_link"/><child link="r_arm3_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3" upper="1.5" velocity="6" effort="30"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_arm4_link">
    <inertial><origin xyz="0 -0 -0.1" rpy="0 0 0"/><mass value="0.6"/><inertia ixx="0.001415" ixy="0" ixz="0" iyy="0.001415" iyz="0" izz="0.00027"/></inertial>
    <visual><origin xyz="0 -0 -0.1"/><geometry><cylinder radius="0.03" length="0.16"/></geometry></visual>
    <collision><origin xyz="0 -0 -0.1"/><geometry><cylinder radius="0.03" length="0.16"/></geometry></collision>
  </link>
  <joint name="r_elbow_pitch" type="revolute">
    <parent link="r_arm3_link"/><child link="r_arm4_link"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0" velocity="6" effort="30"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_arm5_link">
    <inertial><origin xyz="0 -0 0" rpy="0 0 0"/><mass value="0.1"/><inertia ixx="2.08333333e-05" ixy="0" ixz="0" iyy="2.08333333e-05" iyz="0" izz="2.66666667e-05"/></inertial>
    <visual><origin xyz="0 -0 0"/><geometry><box size="0.04 0.04 0.03"/></geometry></visual>
    <collision><origin xyz="0 -0 0"/><geometry><box size="0.04 0.04 0.03"/></geometry></collision>
  </link>
  <joint name="r_wrist_pitch" type="revolute">
    <parent link="r_arm4_link"/><child link="r_arm5_link"/>
    <origin xyz="0 0 -0.2" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" velocity="6" effort="15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_arm6_link">
    <inertial><origin xyz="0 -0 -0.04" rpy="0 0 0"/><mass value="0.25"/><inertia ixx="0.000152083333" ixy="0" ixz="0" iyy="0.000266666667" iyz="0" izz="0.000152083333"/></inertial>
    <visual><origin xyz="0 -0 -0.04"/><geometry><box size="0.08 0.03 0.08"/></geometry></visual>
    <collision><origin xyz="0 -0 -0.04"/><geometry><box size="0.08 0.03 0.08"/></geometry></collision>
  </link>
  <joint name="r_wrist_roll" type="revolute">
    <parent link="r_arm5_link"/><child link="r_arm6_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.2" upper="1.2" velocity="6" effort="15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_palm">
    <inertial><origin xyz="0 0 0"/><mass value="1e-06"/><inertia ixx="1e-12" ixy="0" ixz="0" iyy="1e-12" iyz="0" izz="1e-12"/></inertial>
  </link>
  <joint name="r_palm_fixed" type="fixed">
    <parent link="r_arm6_link"/><child link="r_palm"/>
    <origin xyz="0 -0 -0.08" rpy="0 0 0"/>
  </joint>
  <link name="r_finger_link">
    <inertial><origin xyz="0 -0 -0.03" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="1.66666667e-05" ixy="0" ixz="0" iyy="1.66666667e-05" iyz="0" izz="3.33333333e-06"/></inertial>
    <visual><origin xyz="0 -0 -0.03"/><geometry><box size="0.02 0.02 0.06"/></geometry></visual>
    <collision><origin xyz="0 -0 -0.03"/><geometry><box size="0.02 0.02 0.06"/></geometry></collision>
  </link>
  <joint name="r_gripper" type="revolute">
    <parent link="r_arm6_link"/><child link="r_finger_link"/>
    <origin xyz="0.05 0 -0.01" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.8" velocity="4" effort="5"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="neck_link">
    <inertial><origin xyz="0 0 0.015" rpy="0 0 0"/><mass value="0.2"/><inertia ixx="4.625e-05" ixy="0" ixz="0" iyy="4.625e-05" iyz="0" izz="6.25e-05"/></inertial>
    <visual><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.025" length="0.03"/></geometry></visual>
    <collision><origin xyz="0 0 0.015"/><geometry><cylinder radius="0.025" length="0.03"/></geometry></collision>
  </link>
  <joint name="neck_yaw" type="revolute">
    <parent link="torso"/><child link="neck_link"/>
    <origin xyz="0 0 0.37" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" velocity="4" effort="8"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="head_link">
    <inertial><origin xyz="0 0 0.06" rpy="0 0 0"/><mass value="1.7"/><inertia ixx="0.00408" ixy="0" ixz="0" iyy="0.00481666667" iyz="0" izz="0.00481666667"/></inertial>
    <visual><origin xyz="0 0 0.06"/><geometry><box size="0.14 0.12 0.12"/></geometry></visual>
    <collision><origin xyz="0 0 0.06"/><geometry><box size="0.14 0.12 0.12"/></geometry></collision>
  </link>
  <joint name="neck_pitch" type="revolute">
    <parent link="neck_link"/><child link="head_link"/>
    <origin xyz="0 0 0.03" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6" upper="0.8" velocity="4" effort="8"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="l_eye_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="4.47916667e-06" ixy="0" ixz="0" iyy="4.47916667e-06" iyz="0" izz="5.625e-06"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><cylinder radius="0.015" length="0.02"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><cylinder radius="0.015" length="0.02"/></geometry></collision>
  </link>
  <joint name="l_eye_yaw" type="revolute">
    <parent link="head_link"/><child link="l_eye_link"/>
    <origin xyz="0.06 0.03 0.07" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" velocity="4" effort="1"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="r_eye_link">
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.05"/><inertia ixx="4.47916667e-06" ixy="0" ixz="0" iyy="4.47916667e-06" iyz="0" izz="5.625e-06"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><cylinder radius="0.015" length="0.02"/></geometry></visual>
    <collision><origin xyz="0 0 0"/><geometry><cylinder radius="0.015" length="0.02"/></geometry></collision>
  </link>
  <joint name="r_eye_yaw" type="revolute">
    <parent link="head_link"/><child link="r_eye_link"/>
    <origin xyz="0.06 -0.03 0.07" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" velocity="4" effort="1"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
</robot>
