<?xml version="1.0"?>
<!-- Thymio II for the PyBullet twin. Every number and its source: README.md beside this file.
     Frames: base_link at the axle midpoint, x forward, y left, z up; the axle stands 22 mm above the floor. -->
<robot name="thymio2">
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="meshes/body.obj" scale="1 1 1"/></geometry>
      <material name="white"><color rgba="0.95 0.95 0.95 1"/></material>
    </visual>
    <collision>
      <!-- the body as its bounding box: x -36.9..75 mm, y +-58.5 mm, z 6..53 mm above the floor -->
      <origin xyz="0.01905 0 0.0075" rpy="0 0 0"/>
      <geometry><box size="0.1119 0.117 0.047"/></geometry>
    </collision>
    <inertial>
      <origin xyz="0.01905 0 0.0075" rpy="0 0 0"/>
      <mass value="0.195"/>
      <inertia ixx="2.58e-4" ixy="0" ixz="0" iyy="2.40e-4" iyz="0" izz="4.26e-4"/>
    </inertial>
  </link>

  <link name="left_wheel">
    <visual>
      <geometry><mesh filename="meshes/wheel.obj" scale="1 1 1"/></geometry>
      <material name="black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
    <collision>
      <!-- a sphere of the wheel radius: one contact point on the tyre's midline, so the rolling radius is
           exactly 22 mm and the track exactly 94 mm, and contacts are cheap (README) -->
      <geometry><sphere radius="0.022"/></geometry>
    </collision>
    <inertial>
      <mass value="0.024"/>
      <inertia ixx="3.35e-6" ixy="0" ixz="0" iyy="5.81e-6" iyz="0" izz="3.35e-6"/>
    </inertial>
    <contact><lateral_friction value="1.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.047 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="right_wheel">
    <visual>
      <geometry><mesh filename="meshes/wheel.obj" scale="1 1 1"/></geometry>
      <material name="black"><color rgba="0.1 0.1 0.1 1"/></material>
    </visual>
    <collision>
      <!-- a sphere of the wheel radius: one contact point on the tyre's midline, so the rolling radius is
           exactly 22 mm and the track exactly 94 mm, and contacts are cheap (README) -->
      <geometry><sphere radius="0.022"/></geometry>
    </collision>
    <inertial>
      <mass value="0.024"/>
      <inertia ixx="3.35e-6" ixy="0" ixz="0" iyy="5.81e-6" iyz="0" izz="3.35e-6"/>
    </inertial>
    <contact><lateral_friction value="1.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.047 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <link name="caster">
    <visual>
      <geometry><mesh filename="meshes/caster.obj" scale="1 1 1"/></geometry>
      <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>
    </visual>
    <collision>
      <geometry><sphere radius="0.0096"/></geometry>
    </collision>
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1.84e-7" ixy="0" ixz="0" iyy="1.84e-7" iyz="0" izz="1.84e-7"/>
    </inertial>
    <contact><lateral_friction value="0.0"/><rolling_friction value="0.0"/><spinning_friction value="0.0"/></contact>
  </link>
  <joint name="caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="caster"/>
    <!-- caster centre 61 mm ahead of the axle, touching the floor: z = 9.6 - 22 mm -->
    <origin xyz="0.061 0 -0.0124" rpy="0 0 0"/>
  </joint>
</robot>
