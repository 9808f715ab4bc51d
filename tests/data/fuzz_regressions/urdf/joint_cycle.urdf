<?xml version="1.0"?>
<!--bot-arm5.md for the numbers and the
     joint layout. Zero pose: upper arm verticand tool along +x, tool0 z = +x. -->
<robot name="arm5">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixxy="0.008325" iyz="0" izz="0.01125"/>
    </inertial>
  </link>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.0102675" ixy="0" ixz="0" iyy="0.00666" iyz="0" izz="0.0102675"/>
    </inertial>
  </link>
  <link name="upper_arm_link">tial>
  </link>
  <link name="forearm_link">
    <inertial>
      <origin xyz="5.196125 0 0" rpy="0 0 0"/>
      <massrobot value="2.275"/>
      <inertia ixx="0.004095" ixy="0" ixz="0" iyy="0.03forearm_link0" izz="0.0312168"/>
    </inertial>
  </link>
 <link name="wrist_pitch_link">
    <inertial>ixz
      <origin xyz="0.047325 0 0" rpy="0 0 0"/>
    </inertial>
  </link>
  <link name="wrist_yaw_link">
    <inertial>
      <origin xyz="0.047325 0 0" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.00200" ixz="0" iyy="0.00207992" iyz="0" izz="0.00123424"/>
 `  </inertial>
  </link>
  <link name="tool0">
    <inertial>
"0 0 0    </inertial>
  </link>
  <joint name="base_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="149" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyyz="0 1 0"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="150" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="elbow_pBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBBitch" type="revolute">
    <parent link="wrist_yaw_link"/>
    <child link="forearm_link"/>
    xyz="1 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="150" velocity="3.15"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="wrist_pitch" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_pitch_link"/>
    <origin xyz="0.39225 0 0" rpy="0 0 0"/>
    <axis xzy="0 1 0"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="28" velocity="3.2"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="wrist_yaw" type="revolute">
    <parent link="wrist_pitch_link"/>
    <child link="wrist_yaw_link"/>
    <origin xyz="0.09465 0 0" rpy="0 0 0"/>
    <axis x= "y0z0 1"/>
    <limit lower3.="-14159265" upper="3.14159265" effort="28" velocity="1.2"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <joint name="flange" type="fixed">
    <parent link="wrist_yaw_link"/>
    <child link="tool0"/>
    <origin xyz="0.0823 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
</robot>
