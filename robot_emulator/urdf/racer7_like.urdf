<?xml version="1.0"?>
<!--
  A RACER-7-1.4-like 6R arm for the dob_control robot emulator. NOT the maker's model.

  Kinematics (docs/reference.md section 1.2, from the maker's public description), written
  here with every frame parallel to base_link (z up, x forward) at q = 0, where the upper arm
  is vertical and the forearm horizontal along +x:
    J1 (axis z)  at z 0.1766 above the base.
    J2 (axis y)  offset (0.15, 0.09, 0.25344) from J1. The maker's description writes
                 -0.25344 because its J1 frame has z pointing down; with z up it is +0.25344.
    J3 (axis y)  upper arm 0.58996 along z.
    J4 (axis x)  offset (0, -0.091, 0.08925) from J3 (elbow offset; the maker's -0.091 along
                 x of its rotated frame is the forearm's start, folded into the 0.593 below).
    J5 (axis y)  forearm 0.593 along x with 0.04825 lateral.
    J6 (axis x)  wrist to flange 0.086 along x.
    tool0        = flange (no tool), x axis = tool axis.
  Lateral offsets along y lie along the J2/J3 axes at q = 0 and only shift the TCP sideways.
  Reach from the J2 axis: 0.15 + 0.58996 + hypot(0.593, 0.08925) + 0.086 = 1.43 m.
  Joint limits (rad) as in docs/reference.md section 1.2. J3 in -2.93..0: with this sign
  convention positive J2 tilts the upper arm forward and the forearm points down when
  q2 + q3 > 0.

  Masses and inertias are ESTIMATES (the maker publishes ~178 kg total, 7 kg payload), from
  simple solids about each link's centre of mass:
    link_1 turret      50 kg  solid cylinder r 0.16 h 0.30 (z)
    link_2 upper arm   32 kg  box 0.16 x 0.20 x 0.59 (long along z)
    link_3 elbow       28 kg  box 0.28 x 0.22 x 0.22, carries the J4..J6 motors
    link_4 forearm     12 kg  tube as solid cylinder r 0.065 l 0.593 (x)
    link_5 wrist        4 kg  cylinder r 0.055 h 0.12 (y)
    link_6 flange+load  4 kg  cylinder r 0.05 h 0.06 (x): 1 kg flange + 3 kg of payload
  Motor rotor inertias and joint stiffness (not URDF quantities) are in arm_model.py.
-->
<robot name="racer7_like">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.08"/>
      <mass value="45"/>
      <inertia ixx="0.5" iyy="0.5" izz="0.6" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.1766" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.88" upper="2.88" effort="900" velocity="3.5"/>
  </joint>
  <link name="link_1">
    <inertial>
      <origin xyz="0.05 0.02 0.15"/>
      <mass value="50"/>
      <inertia ixx="0.695" iyy="0.695" izz="0.64" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.15 0.09 0.25344" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.48" upper="2.71" effort="900" velocity="3.0"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0 0 0.295"/>
      <mass value="32"/>
      <inertia ixx="1.0349" iyy="0.9965" izz="0.1749" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0.58996" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.93" upper="0" effort="400" velocity="3.5"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0.04 -0.04 0.05"/>
      <mass value="28"/>
      <inertia ixx="0.2259" iyy="0.2959" izz="0.2959" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 -0.091 0.08925" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.67" upper="3.67" effort="60" velocity="7.0"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0.30 0 0"/>
      <mass value="12"/>
      <inertia ixx="0.02535" iyy="0.3643" izz="0.3643" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.593 0.04825 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.36" upper="2.36" effort="60" velocity="7.0"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0.03 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.007825" iyy="0.00605" izz="0.007825" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.086 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-47.1" upper="47.1" effort="30" velocity="10.0"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="0.02 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.005" iyy="0.0037" izz="0.0037" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>

  <joint name="flange" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>
