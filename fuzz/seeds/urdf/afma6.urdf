<?xml version="1.0"?>
<!--
  afma6.urdf: a six-DOF Cartesian (gantry) robot modelled on the AFMA6 of the
  report's experiments (section 6.2): three prismatic axes x, y, z carry a
  three-axis revolute wrist (pan about the vertical, tilt about a horizontal
  axis, roll about the tool axis) holding a camera.

  Joint limits are those of the published AFMA6 model:
    joint1_x q0 in [-0.7501, 0.6001] m     joint4_pan  q3 in [-2.7301, 2.7301] rad
    joint2_y q1 in [-0.6501, 0.6701] m     joint5_tilt q4 in [-0.3001, 2.4801] rad
    joint3_z q2 in [-0.5001, 0.4601] m     joint6_roll q5 in [-1.5901, 1.5901] rad
  The axis of joint6_roll is offset by 0.06924 m from the axis of joint5_tilt
  (the AFMA6 wrist offset between its last two axes; here the common
  perpendicular is the tilt link's -z).

  NOT MODELLED: on the real AFMA6 the last two joints are mechanically coupled
  (turning joint 5 also turns joint 6 by a fixed ratio). A joint coupling of
  that kind cannot be expressed in URDF (<mimic> makes a joint follow another,
  it does not add a coupling term to an actuated joint), so it is left out:
  here every joint is independent.

  Frames: world z up, floor at z = 0; the root link base_link is the world
  frame. At q = 0 the tool axis points along world +x, horizontally; a
  positive joint5_tilt turns it down towards the floor. The `camera` link is
  the optical frame: z forward (along the tool axis), x right, y down (image
  rows). It has no geometry or mass on purpose (a pure frame, as in ROS
  `*_optical_frame` links); the camera body is the `camera_housing` link.
  With q = 0 the pan axis ends at z = 1.25 m, the tilt axis is at 1.15 m and
  the camera at 1.081 m, looking horizontally; with q4 = 0.55 rad (31.5 deg
  below horizontal) the camera is at about 0.99 m.
-->
<robot name="afma6">
  <material name="frame_grey"><color rgba="0.55 0.57 0.60 1.0"/></material>
  <material name="axis_blue"><color rgba="0.20 0.35 0.70 1.0"/></material>
  <material name="wrist_orange"><color rgba="0.90 0.50 0.15 1.0"/></material>
  <material name="camera_black"><color rgba="0.10 0.10 0.10 1.0"/></material>

  <!-- Fixed gantry: four posts on the floor and two rails along x at z = 2.3 m. -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 1.6" rpy="0 0 0"/>
      <mass value="300"/>
      <inertia ixx="276.25" ixy="0" ixz="0" iyy="328.25" iyz="0" izz="340.0"/>
    </inertial>
    <visual>
      <origin xyz="1.4 1.2 1.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 2.3"/></geometry>
      <material name="frame_grey"/>
    </visual>
    <visual>
      <origin xyz="1.4 -1.2 1.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 2.3"/></geometry>
      <material name="frame_grey"/>
    </visual>
    <visual>
      <origin xyz="-1.4 1.2 1.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 2.3"/></geometry>
      <material name="frame_grey"/>
    </visual>
    <visual>
      <origin xyz="-1.4 -1.2 1.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 2.3"/></geometry>
      <material name="frame_grey"/>
    </visual>
    <visual>
      <origin xyz="0 1.2 2.36" rpy="0 0 0"/>
      <geometry><box size="2.92 0.12 0.12"/></geometry>
      <material name="frame_grey"/>
    </visual>
    <visual>
      <origin xyz="0 -1.2 2.36" rpy="0 0 0"/>
      <geometry><box size="2.92 0.12 0.12"/></geometry>
      <material name="frame_grey"/>
    </visual>
    <collision>
      <origin xyz="1.4 1.2 1.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 2.3"/></geometry>
    </collision>
    <collision>
      <origin xyz="1.4 -1.2 1.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 2.3"/></geometry>
    </collision>
    <collision>
      <origin xyz="-1.4 1.2 1.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 2.3"/></geometry>
    </collision>
    <collision>
      <origin xyz="-1.4 -1.2 1.15" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 2.3"/></geometry>
    </collision>
  </link>

  <!-- Axis 1: the bridge, sliding along the rails (world x). -->
  <joint name="joint1_x" type="prismatic">
    <parent link="base_link"/>
    <child link="carriage_x"/>
    <origin xyz="0 0 2.3" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.7501" upper="0.6001" effort="2000" velocity="0.6"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="carriage_x">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="40"/>
      <inertia ixx="20.92" ixy="0" ixz="0" iyy="0.1707" iyz="0" izz="20.92"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 2.5 0.16"/></geometry>
      <material name="axis_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.16 2.5 0.16"/></geometry>
    </collision>
  </link>

  <!-- Axis 2: the carriage, sliding along the bridge (world y). -->
  <joint name="joint2_y" type="prismatic">
    <parent link="carriage_x"/>
    <child link="carriage_y"/>
    <origin xyz="0 0 -0.15" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.6501" upper="0.6701" effort="1500" velocity="0.6"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="carriage_y">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="15"/>
      <inertia ixx="0.137" ixy="0" ixz="0" iyy="0.137" iyz="0" izz="0.225"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 0.14"/></geometry>
      <material name="axis_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.3 0.14"/></geometry>
    </collision>
  </link>

  <!-- Axis 3: the vertical column (world z). -->
  <joint name="joint3_z" type="prismatic">
    <parent link="carriage_y"/>
    <child link="column_z"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5001" upper="0.4601" effort="1500" velocity="0.6"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="column_z">
    <inertial>
      <origin xyz="0 0 -0.35" rpy="0 0 0"/>
      <mass value="20"/>
      <inertia ixx="2.041" ixy="0" ixz="0" iyy="2.041" iyz="0" izz="0.048"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.35" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 1.1"/></geometry>
      <material name="frame_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.35" rpy="0 0 0"/>
      <geometry><box size="0.12 0.12 1.1"/></geometry>
    </collision>
  </link>

  <!-- Axis 4: wrist pan about the vertical. -->
  <joint name="joint4_pan" type="revolute">
    <parent link="column_z"/>
    <child link="wrist_pan"/>
    <origin xyz="0 0 -0.9" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.7301" upper="2.7301" effort="60" velocity="1.5"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_pan">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3"/>
      <inertia ixx="0.0063" ixy="0" ixz="0" iyy="0.0063" iyz="0" izz="0.0054"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="wrist_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </collision>
  </link>

  <!-- Axis 5: wrist tilt about a horizontal axis; positive turns the tool axis down. -->
  <joint name="joint5_tilt" type="revolute">
    <parent link="wrist_pan"/>
    <child link="wrist_tilt"/>
    <origin xyz="0 0 -0.1" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.3001" upper="2.4801" effort="40" velocity="1.5"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="wrist_tilt">
    <inertial>
      <origin xyz="0 0 -0.035" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.00365" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.00365"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
      <material name="wrist_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.035" rpy="0 0 0"/>
      <geometry><box size="0.08 0.06 0.07"/></geometry>
      <material name="wrist_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.12"/></geometry>
    </collision>
  </link>

  <!-- Axis 6: roll about the tool axis, 0.06924 m from the tilt axis. -->
  <joint name="joint6_roll" type="revolute">
    <parent link="wrist_tilt"/>
    <child link="tool_flange"/>
    <origin xyz="0 0 -0.06924" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5901" upper="1.5901" effort="20" velocity="2.0"/>
    <dynamics damping="0.0" friction="0.0"/>
  </joint>
  <link name="tool_flange">
    <inertial>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0008" ixy="0" ixz="0" iyy="0.000933" iyz="0" izz="0.000933"/>
    </inertial>
    <visual>
      <origin xyz="0.04 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
      <material name="wrist_orange"/>
    </visual>
    <collision>
      <origin xyz="0.04 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
    </collision>
  </link>

  <!-- The camera body, bolted to the flange. -->
  <joint name="camera_mount" type="fixed">
    <parent link="tool_flange"/>
    <child link="camera_housing"/>
    <origin xyz="0.125 0 0" rpy="0 0 0"/>
  </joint>
  <link name="camera_housing">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.000283" ixy="0" ixz="0" iyy="0.00039" iyz="0" izz="0.000433"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.07 0.06"/></geometry>
      <material name="camera_black"/>
    </visual>
    <visual>
      <origin xyz="0.055 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.02"/></geometry>
      <material name="camera_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.09 0.07 0.06"/></geometry>
    </collision>
  </link>

  <!-- The optical frame: z forward, x right, y down (rpy = -pi/2, 0, -pi/2). -->
  <joint name="camera_optical" type="fixed">
    <parent link="camera_housing"/>
    <child link="camera"/>
    <origin xyz="0.065 0 0" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
  </joint>
  <link name="camera"/>
</robot>
