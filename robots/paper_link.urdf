<?xml version="1.0"?>
<!-- The 1-DOF link of the TDCAC paper's simulation (Fig. 5: l = 1.0 m, m = 1.0 kg): a
     point-like 1 kg mass at the end of a massless 1 m rod on a horizontal revolute axis,
     hanging down at q = 0 (gravity acts; the paper is silent on the plane of motion). -->
<robot name="paper_link">
  <link name="base">
    <inertial>
      <mass value="5.0"/>
      <origin xyz="0 0 0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.1"/></geometry>
      <material name="base_grey"><color rgba="0.55 0.55 0.6 1"/></material>
    </visual>
  </link>
  <link name="rod">
    <inertial>
      <!-- the mass at l = 1.0 m; a 2 cm ball's own inertia (1.6e-4 kg m^2) keeps it
           point-like: M = m l^2 + 1.6e-4 = 1.00016 kg m^2 about the joint -->
      <mass value="1.0"/>
      <origin xyz="0 0 -1.0"/>
      <inertia ixx="1.6e-4" ixy="0" ixz="0" iyy="1.6e-4" iyz="0" izz="1.6e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.5"/>
      <geometry><cylinder radius="0.005" length="1.0"/></geometry>
      <material name="rod_grey"><color rgba="0.3 0.3 0.35 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 -1.0"/>
      <geometry><sphere radius="0.02"/></geometry>
      <material name="mass_orange"><color rgba="0.95 0.5 0.1 1"/></material>
    </visual>
  </link>
  <joint name="joint" type="revolute">
    <parent link="base"/>
    <child link="rod"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="50" velocity="10.0"/>
  </joint>
</robot>
