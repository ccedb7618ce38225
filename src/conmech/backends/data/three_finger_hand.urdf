<?xml version="1.0"?>
<!-- A three-finger hand for conmech's grasping example (three-finger-grasp): a fixed palm with
     three 3-DOF fingers at 120 degrees. Each finger: a yaw joint about the vertical at its base
     (f?_yaw), then two flexion joints about the finger's tangent axis (f?_mcp, f?_pip), links of
     0.06 m and 0.05 m, and a fixed fingertip frame f?_tip at the distal end (the centre of the
     round fingertip that touches the object). The zero configuration has the fingers straight up;
     positive flexion bends a finger toward the palm's axis. Visual cylinders only (the
     fingertips' spheres and the object are added in MJCF). Written for conmech (BSD-3-Clause). -->
<robot name="three_finger_hand">
  <link name="palm">
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.095" length="0.02"/></geometry>
      <material name="palm"><color rgba="0.55 0.6 0.65 1"/></material>
    </visual>
    <inertial>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.0008" iyz="0" izz="0.0015"/>
    </inertial>
  </link>
  <joint name="f1_yaw" type="revolute">
    <parent link="palm"/>
    <child link="f1_base"/>
    <origin xyz="4.5924255e-18 0.075 0" rpy="0 0 4.71238898038"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="5" velocity="5"/>
  </joint>
  <link name="f1_base">
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.02"/></geometry>
      <material name="base"><color rgba="0.35 0.4 0.45 1"/></material>
    </visual>
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="9.86667e-07" ixy="0" ixz="0" iyy="9.86667e-07" iyz="0" izz="6.4e-07"/>
    </inertial>
  </link>
  <joint name="f1_mcp" type="revolute">
    <parent link="f1_base"/>
    <child link="f1_proximal"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="2.0" effort="5" velocity="5"/>
  </joint>
  <link name="f1_proximal">
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.008" length="0.06"/></geometry>
      <material name="proximal"><color rgba="0.7 0.72 0.75 1"/></material>
    </visual>
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="9.48e-06" ixy="0" ixz="0" iyy="9.48e-06" iyz="0" izz="9.6e-07"/>
    </inertial>
  </link>
  <joint name="f1_pip" type="revolute">
    <parent link="f1_proximal"/>
    <child link="f1_distal"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="2.6" effort="5" velocity="5"/>
  </joint>
  <link name="f1_distal">
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.007" length="0.05"/></geometry>
      <material name="distal"><color rgba="0.7 0.72 0.75 1"/></material>
    </visual>
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="4.48667e-06" ixy="0" ixz="0" iyy="4.48667e-06" iyz="0" izz="6.4e-07"/>
    </inertial>
  </link>
  <joint name="f1_tip_joint" type="fixed">
    <parent link="f1_distal"/>
    <child link="f1_tip"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
  <link name="f1_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="3e-07" ixy="0" ixz="0" iyy="3e-07" iyz="0" izz="3e-07"/>
    </inertial>
  </link>
  <joint name="f2_yaw" type="revolute">
    <parent link="palm"/>
    <child link="f2_base"/>
    <origin xyz="-0.0649519053 -0.0375 0" rpy="0 0 6.80678408278"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="5" velocity="5"/>
  </joint>
  <link name="f2_base">
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.02"/></geometry>
      <material name="base"><color rgba="0.35 0.4 0.45 1"/></material>
    </visual>
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="9.86667e-07" ixy="0" ixz="0" iyy="9.86667e-07" iyz="0" izz="6.4e-07"/>
    </inertial>
  </link>
  <joint name="f2_mcp" type="revolute">
    <parent link="f2_base"/>
    <child link="f2_proximal"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="2.0" effort="5" velocity="5"/>
  </joint>
  <link name="f2_proximal">
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.008" length="0.06"/></geometry>
      <material name="proximal"><color rgba="0.7 0.72 0.75 1"/></material>
    </visual>
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="9.48e-06" ixy="0" ixz="0" iyy="9.48e-06" iyz="0" izz="9.6e-07"/>
    </inertial>
  </link>
  <joint name="f2_pip" type="revolute">
    <parent link="f2_proximal"/>
    <child link="f2_distal"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="2.6" effort="5" velocity="5"/>
  </joint>
  <link name="f2_distal">
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.007" length="0.05"/></geometry>
      <material name="distal"><color rgba="0.7 0.72 0.75 1"/></material>
    </visual>
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="4.48667e-06" ixy="0" ixz="0" iyy="4.48667e-06" iyz="0" izz="6.4e-07"/>
    </inertial>
  </link>
  <joint name="f2_tip_joint" type="fixed">
    <parent link="f2_distal"/>
    <child link="f2_tip"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
  <link name="f2_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="3e-07" ixy="0" ixz="0" iyy="3e-07" iyz="0" izz="3e-07"/>
    </inertial>
  </link>
  <joint name="f3_yaw" type="revolute">
    <parent link="palm"/>
    <child link="f3_base"/>
    <origin xyz="0.0649519053 -0.0375 0" rpy="0 0 8.90117918517"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="5" velocity="5"/>
  </joint>
  <link name="f3_base">
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.02"/></geometry>
      <material name="base"><color rgba="0.35 0.4 0.45 1"/></material>
    </visual>
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="9.86667e-07" ixy="0" ixz="0" iyy="9.86667e-07" iyz="0" izz="6.4e-07"/>
    </inertial>
  </link>
  <joint name="f3_mcp" type="revolute">
    <parent link="f3_base"/>
    <child link="f3_proximal"/>
    <origin xyz="0 0 0.02" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="2.0" effort="5" velocity="5"/>
  </joint>
  <link name="f3_proximal">
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><cylinder radius="0.008" length="0.06"/></geometry>
      <material name="proximal"><color rgba="0.7 0.72 0.75 1"/></material>
    </visual>
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="9.48e-06" ixy="0" ixz="0" iyy="9.48e-06" iyz="0" izz="9.6e-07"/>
    </inertial>
  </link>
  <joint name="f3_pip" type="revolute">
    <parent link="f3_proximal"/>
    <child link="f3_distal"/>
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="2.6" effort="5" velocity="5"/>
  </joint>
  <link name="f3_distal">
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.007" length="0.05"/></geometry>
      <material name="distal"><color rgba="0.7 0.72 0.75 1"/></material>
    </visual>
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="0.02"/>
      <inertia ixx="4.48667e-06" ixy="0" ixz="0" iyy="4.48667e-06" iyz="0" izz="6.4e-07"/>
    </inertial>
  </link>
  <joint name="f3_tip_joint" type="fixed">
    <parent link="f3_distal"/>
    <child link="f3_tip"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
  <link name="f3_tip">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.005"/>
      <inertia ixx="3e-07" ixy="0" ixz="0" iyy="3e-07" iyz="0" izz="3e-07"/>
    </inertial>
  </link>
</robot>
