<?xml version="1.0"?>
<!-- A three-finger hand for conmech's grasping example (three-finger-grasp): a fixed palm with
     three 3-DOF fingers at 120 degrees. Each finger: a yaw joint about the vertical at its base
     (f?_yaw), then two flexion joints about the finger's tangent axis (f?_mcp, f?_pip), links of
     0.06 m and 0.05 m, and a fixed fingertip frame f?_tip at the distal end (the centre of the
     round fingertip that touches the object). The zero configuration has the fingers straight up;
     positive flexion bends a finger toward the palm's axis. Written for conmech (BSD-3-Clause). -->
<robot name="three_finger_hand">
  <link name="palm">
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
    <limit lower="-0.5" upper="2.0" effort="5" velocity="5"/>
  </joint>
  <link name="f1_proximal">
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
    <limit lower="-0.5" upper="2.2" effort="5" velocity="5"/>
  </joint>
  <link name="f1_distal">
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
    <limit lower="-0.5" upper="2.0" effort="5" velocity="5"/>
  </joint>
  <link name="f2_proximal">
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
    <limit lower="-0.5" upper="2.2" effort="5" velocity="5"/>
  </joint>
  <link name="f2_distal">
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
    <limit lower="-0.5" upper="2.0" effort="5" velocity="5"/>
  </joint>
  <link name="f3_proximal">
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
    <limit lower="-0.5" upper="2.2" effort="5" velocity="5"/>
  </joint>
  <link name="f3_distal">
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
