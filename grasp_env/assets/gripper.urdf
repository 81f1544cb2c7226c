<?xml version="1.0"?>
<!-- Parallel two-jaw gripper (about 85 mm stroke) with an eye-in-hand RGBD camera.
     Frame of gripper_base: the flange face; +z is the approach axis (out of the flange), +x the jaw
     closing axis. Each finger is a prismatic joint: 0 = pad face on the axis, 0.0425 = fully open,
     so the opening between pads is twice the joint value. The tool centre point (TCP) is the
     fingertip centre, 0.135 m along +z. The camera looks along +z from the side of the palm. -->
<robot name="jaw_gripper">
  <material name="steel"><color rgba="0.55 0.57 0.6 1"/></material>
  <material name="black"><color rgba="0.12 0.12 0.12 1"/></material>
  <material name="pad"><color rgba="0.2 0.2 0.25 1"/></material>

  <link name="gripper_base">
    <inertial>
      <origin xyz="0 0 0.055"/>
      <mass value="0.9"/>
      <inertia ixx="0.0012" ixy="0" ixz="0" iyy="0.0016" iyz="0" izz="0.0012"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.015"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
      <material name="steel"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.06"/>
      <geometry><box size="0.13 0.05 0.06"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.015"/>
      <geometry><cylinder radius="0.04" length="0.03"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 0 0.06"/>
      <geometry><box size="0.13 0.05 0.06"/></geometry>
    </collision>
  </link>

  <link name="camera_link">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.01"/>
      <geometry><box size="0.06 0.025 0.02"/></geometry>
      <material name="black"/>
    </visual>
  </link>
  <joint name="camera_joint" type="fixed">
    <parent link="gripper_base"/>
    <child link="camera_link"/>
    <origin xyz="0 0.065 0.07"/>
  </joint>

  <link name="tcp">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/>
    </inertial>
  </link>
  <joint name="tcp_joint" type="fixed">
    <parent link="gripper_base"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.135"/>
  </joint>

  <link name="left_finger">
    <inertial>
      <origin xyz="-0.004 0 0.0225"/>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
    <visual>
      <origin xyz="-0.004 0 0.0225"/>
      <geometry><box size="0.008 0.022 0.045"/></geometry>
      <material name="pad"/>
    </visual>
    <collision>
      <origin xyz="-0.004 0 0.0225"/>
      <geometry><box size="0.008 0.022 0.045"/></geometry>
    </collision>
  </link>
  <joint name="left_finger_joint" type="prismatic">
    <parent link="gripper_base"/>
    <child link="left_finger"/>
    <origin xyz="0 0 0.09"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.0425" effort="40" velocity="0.3"/>
  </joint>

  <link name="right_finger">
    <inertial>
      <origin xyz="0.004 0 0.0225"/>
      <mass value="0.05"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.004 0 0.0225"/>
      <geometry><box size="0.008 0.022 0.045"/></geometry>
      <material name="pad"/>
    </visual>
    <collision>
      <origin xyz="0.004 0 0.0225"/>
      <geometry><box size="0.008 0.022 0.045"/></geometry>
    </collision>
  </link>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="gripper_base"/>
    <child link="right_finger"/>
    <origin xyz="0 0 0.09"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.0425" effort="40" velocity="0.3"/>
  </joint>
</robot>
