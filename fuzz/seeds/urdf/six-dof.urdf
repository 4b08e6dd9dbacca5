<?xml version="1.0"?>
<robot name="t">
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <link name="l0"/>
  <link name="l1"><visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><box size="0.1 0.2 0.3"/></geometry><material name="grey"/></visual><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j1" type="prismatic"><parent link="l0"/><child link="l1"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="l2"><visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.2"/></geometry><material name="grey"/></visual><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="l3"><visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><sphere radius="0.04"/></geometry><material name="grey"/></visual><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="l4"><visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><capsule radius="0.02" length="0.1"/></geometry><material name="grey"/></visual><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="l5"><visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><mesh filename="package://afma6/meshes/none.stl" scale="1 1 1"/></geometry><material name="grey"/></visual><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j5" type="revolute"><parent link="l4"/><child link="l5"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="l6"><visual><origin xyz="0 0 0.05" rpy="0 0 0"/><geometry><mesh filename="missing.dae"/></geometry><material name="grey"/></visual><collision><geometry><box size="0.1 0.1 0.1"/></geometry></collision><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <joint name="j6" type="continuous"><parent link="l5"/><child link="l6"/><origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="camera"/>
  <joint name="cam" type="fixed"><parent link="l6"/><child link="camera"/><origin xyz="0.1 0 0" rpy="0 0 0"/></joint>
</robot>
