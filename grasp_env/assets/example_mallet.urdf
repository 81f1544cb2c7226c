<?xml version="1.0"?>
<!-- An example user URDF: a wooden block (50 x 50 x 80 mm, 0.14 kg) with a rubber cap on a fixed joint.
     Its link frame is at the block's centre, so resolve_objects must shift it to stand on the table. -->
<robot name="example_mallet">
  <link name="block">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.14"/>
      <inertia ixx="0.000104" ixy="0" ixz="0" iyy="0.000104" iyz="0" izz="0.0000583"/>
    </inertial>
    <visual>
      <geometry><box size="0.05 0.05 0.08"/></geometry>
      <material name="wood"><color rgba="0.8 0.6 0.4 1"/></material>
    </visual>
    <collision>
      <geometry><box size="0.05 0.05 0.08"/></geometry>
    </collision>
  </link>
  <link name="cap">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="0.03"/>
      <inertia ixx="0.0000045" ixy="0" ixz="0" iyy="0.0000045" iyz="0" izz="0.0000068"/>
    </inertial>
    <visual>
      <geometry><cylinder radius="0.02" length="0.02"/></geometry>
      <material name="rubber"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
    <collision>
      <geometry><cylinder radius="0.02" length="0.02"/></geometry>
    </collision>
  </link>
  <joint name="block_to_cap" type="fixed">
    <parent link="block"/>
    <child link="cap"/>
    <origin xyz="0 0 0.05"/>
  </joint>
</robot>
