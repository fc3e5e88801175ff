<?xml version="1.0"?>
<!--
  The 2-link vertical manipulator of section 5.1 / Table 2 of
  "Input-To-State Stable Tracking Control Design for Fully Actuated Mechanical
  Systems Using Position Measurements Only".

  m1 = m2 = 3 kg, l1 = l2 = 1 m, J1 = J2 = 3/12 kg m^2 about each link's centre
  of mass (at mid-link), joint damping 1 N m s/rad.

  The arm moves in the vertical x-z plane (gravity along -z).  Both joints
  rotate about -y, so zero joint angles put both links horizontal along +x and
  positive angles lift a link against gravity.  Joint angles are relative
  (r2 = theta2 - theta1 in the paper's absolute link angles).
-->
<robot name="two_link_vertical">
  <material name="grey"><color rgba="0.55 0.55 0.6 1.0"/></material>
  <material name="blue"><color rgba="0.15 0.35 0.8 1.0"/></material>
  <material name="orange"><color rgba="0.95 0.55 0.1 1.0"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.08" length="0.2"/></geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="500" velocity="20"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0024" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.25"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="blue"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="500" velocity="20"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0024" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.25"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="orange"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
