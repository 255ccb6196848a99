<?xml version="1.0"?>
<!-- HUNTER-like quadruped (Lee & Park, section V): 0.6 m head to tail, 0.35 m foot track, about 0.5 m tall, 24 kg.
     Single source of truth for the leg geometry: quadturn.robot parses this file and the controller takes its
     kinematic parameters from there. Leg order LF, RF, LH, RH; joints per leg: abduction (x), hip pitch (y),
     knee pitch (y). Zero configuration: legs straight down. Knee bends backward for q_knee < 0. -->
<robot name="hunter">
  <link name="trunk">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="18.0"/>
      <inertia ixx="0.10875" ixy="0" ixz="0" iyy="0.555" iyz="0" izz="0.63375"/>
    </inertial>
    <visual><geometry><box size="0.6 0.25 0.1"/></geometry></visual>
    <collision><geometry><box size="0.6 0.25 0.1"/></geometry></collision>
  </link>
  <joint name="LF_abd" type="revolute">
    <parent link="trunk"/><child link="LF_hip"/>
    <origin xyz="0.3 0.125 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="30" velocity="20"/>
  </joint>
  <link name="LF_hip">
    <inertial>
      <origin xyz="0 0.025 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000370833" ixy="0" ixz="0" iyy="0.000533333" iyz="0" izz="0.000370833"/>
    </inertial>
    <visual><origin xyz="0 0.025 0"/><geometry><box size="0.08 0.05 0.08"/></geometry></visual>
  </link>
  <joint name="LF_hip_pitch" type="revolute">
    <parent link="LF_hip"/><child link="LF_thigh"/>
    <origin xyz="0 0.05 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="40" velocity="20"/>
  </joint>
  <link name="LF_thigh">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.00016"/>
    </inertial>
    <visual><origin xyz="0 0 -0.11"/><geometry><box size="0.04 0.04 0.22"/></geometry></visual>
  </link>
  <joint name="LF_knee" type="revolute">
    <parent link="LF_thigh"/><child link="LF_shank"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="0.0" effort="40" velocity="20"/>
  </joint>
  <link name="LF_shank">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0012325" ixy="0" ixz="0" iyy="0.0012325" iyz="0" izz="4.5e-05"/>
    </inertial>
    <visual><origin xyz="0 0 -0.11"/><geometry><box size="0.03 0.03 0.22"/></geometry></visual>
  </link>
  <joint name="LF_foot_fixed" type="fixed">
    <parent link="LF_shank"/><child link="LF_foot"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
  </joint>
  <link name="LF_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.6e-05" ixy="0" ixz="0" iyy="1.6e-05" iyz="0" izz="1.6e-05"/>
    </inertial>
    <visual><geometry><sphere radius="0.02"/></geometry></visual>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="RF_abd" type="revolute">
    <parent link="trunk"/><child link="RF_hip"/>
    <origin xyz="0.3 -0.125 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="30" velocity="20"/>
  </joint>
  <link name="RF_hip">
    <inertial>
      <origin xyz="0 -0.025 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000370833" ixy="0" ixz="0" iyy="0.000533333" iyz="0" izz="0.000370833"/>
    </inertial>
    <visual><origin xyz="0 -0.025 0"/><geometry><box size="0.08 0.05 0.08"/></geometry></visual>
  </link>
  <joint name="RF_hip_pitch" type="revolute">
    <parent link="RF_hip"/><child link="RF_thigh"/>
    <origin xyz="0 -0.05 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="40" velocity="20"/>
  </joint>
  <link name="RF_thigh">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.00016"/>
    </inertial>
    <visual><origin xyz="0 0 -0.11"/><geometry><box size="0.04 0.04 0.22"/></geometry></visual>
  </link>
  <joint name="RF_knee" type="revolute">
    <parent link="RF_thigh"/><child link="RF_shank"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="0.0" effort="40" velocity="20"/>
  </joint>
  <link name="RF_shank">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0012325" ixy="0" ixz="0" iyy="0.0012325" iyz="0" izz="4.5e-05"/>
    </inertial>
    <visual><origin xyz="0 0 -0.11"/><geometry><box size="0.03 0.03 0.22"/></geometry></visual>
  </link>
  <joint name="RF_foot_fixed" type="fixed">
    <parent link="RF_shank"/><child link="RF_foot"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
  </joint>
  <link name="RF_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.6e-05" ixy="0" ixz="0" iyy="1.6e-05" iyz="0" izz="1.6e-05"/>
    </inertial>
    <visual><geometry><sphere radius="0.02"/></geometry></visual>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="LH_abd" type="revolute">
    <parent link="trunk"/><child link="LH_hip"/>
    <origin xyz="-0.3 0.125 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="30" velocity="20"/>
  </joint>
  <link name="LH_hip">
    <inertial>
      <origin xyz="0 0.025 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000370833" ixy="0" ixz="0" iyy="0.000533333" iyz="0" izz="0.000370833"/>
    </inertial>
    <visual><origin xyz="0 0.025 0"/><geometry><box size="0.08 0.05 0.08"/></geometry></visual>
  </link>
  <joint name="LH_hip_pitch" type="revolute">
    <parent link="LH_hip"/><child link="LH_thigh"/>
    <origin xyz="0 0.05 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="40" velocity="20"/>
  </joint>
  <link name="LH_thigh">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.00016"/>
    </inertial>
    <visual><origin xyz="0 0 -0.11"/><geometry><box size="0.04 0.04 0.22"/></geometry></visual>
  </link>
  <joint name="LH_knee" type="revolute">
    <parent link="LH_thigh"/><child link="LH_shank"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="0.0" effort="40" velocity="20"/>
  </joint>
  <link name="LH_shank">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0012325" ixy="0" ixz="0" iyy="0.0012325" iyz="0" izz="4.5e-05"/>
    </inertial>
    <visual><origin xyz="0 0 -0.11"/><geometry><box size="0.03 0.03 0.22"/></geometry></visual>
  </link>
  <joint name="LH_foot_fixed" type="fixed">
    <parent link="LH_shank"/><child link="LH_foot"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
  </joint>
  <link name="LH_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.6e-05" ixy="0" ixz="0" iyy="1.6e-05" iyz="0" izz="1.6e-05"/>
    </inertial>
    <visual><geometry><sphere radius="0.02"/></geometry></visual>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
  <joint name="RH_abd" type="revolute">
    <parent link="trunk"/><child link="RH_hip"/>
    <origin xyz="-0.3 -0.125 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6" upper="0.6" effort="30" velocity="20"/>
  </joint>
  <link name="RH_hip">
    <inertial>
      <origin xyz="0 -0.025 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000370833" ixy="0" ixz="0" iyy="0.000533333" iyz="0" izz="0.000370833"/>
    </inertial>
    <visual><origin xyz="0 -0.025 0"/><geometry><box size="0.08 0.05 0.08"/></geometry></visual>
  </link>
  <joint name="RH_hip_pitch" type="revolute">
    <parent link="RH_hip"/><child link="RH_thigh"/>
    <origin xyz="0 -0.05 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="1.6" effort="40" velocity="20"/>
  </joint>
  <link name="RH_thigh">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0025" ixy="0" ixz="0" iyy="0.0025" iyz="0" izz="0.00016"/>
    </inertial>
    <visual><origin xyz="0 0 -0.11"/><geometry><box size="0.04 0.04 0.22"/></geometry></visual>
  </link>
  <joint name="RH_knee" type="revolute">
    <parent link="RH_thigh"/><child link="RH_shank"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="0.0" effort="40" velocity="20"/>
  </joint>
  <link name="RH_shank">
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0012325" ixy="0" ixz="0" iyy="0.0012325" iyz="0" izz="4.5e-05"/>
    </inertial>
    <visual><origin xyz="0 0 -0.11"/><geometry><box size="0.03 0.03 0.22"/></geometry></visual>
  </link>
  <joint name="RH_foot_fixed" type="fixed">
    <parent link="RH_shank"/><child link="RH_foot"/>
    <origin xyz="0 0 -0.22" rpy="0 0 0"/>
  </joint>
  <link name="RH_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="1.6e-05" ixy="0" ixz="0" iyy="1.6e-05" iyz="0" izz="1.6e-05"/>
    </inertial>
    <visual><geometry><sphere radius="0.02"/></geometry></visual>
    <collision><geometry><sphere radius="0.02"/></geometry></collision>
  </link>
</robot>
