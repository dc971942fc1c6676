<?xml version="1.0"?>
<!-- RABBIT (Chevallereau et al., IEEE Control Systems Magazine 2003), identified parameters.
     Planar (x forward, z up, joint axes along +y), rooted at the stance foot: the joint
     'stance_pivot' from 'world' is the unactuated point-foot contact; the other four
     joints are actuated. At q = 0 the robot stands straight with both legs together.
     Segment lengths: tibia 0.4 m, femur 0.4 m, torso 0.625 m.
     Masses: torso 12 kg, femur 6.8 kg, tibia 3.2 kg (total 32 kg).
     Inertias about the segment CoM: torso 1.33, femur 0.47, tibia 0.20 kg m^2.
     CoM: torso 0.24 m above the hip, femur 0.11 m below the hip, tibia 0.24 m below the knee.
     No rotor inertia (see rabbit.toml: rotor_inertia). -->
<robot name="rabbit">
  <link name="world"/>
  <joint name="stance_pivot" type="revolute">
    <parent link="world"/>
    <child link="stance_tibia"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="0" velocity="20"/>
  </joint>
  <link name="stance_tibia">  <!-- CoM 0.24 m below the knee = 0.16 m above the foot -->
    <inertial>
      <origin xyz="0 0 0.16" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="stance_knee" type="revolute">
    <parent link="stance_tibia"/>
    <child link="stance_femur"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>
  <link name="stance_femur">  <!-- CoM 0.11 m below the hip -->
    <inertial>
      <origin xyz="0 0 0.29" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.0047"/>
    </inertial>
  </link>
  <joint name="stance_hip" type="revolute">
    <parent link="stance_femur"/>
    <child link="torso"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>
  <link name="torso">  <!-- frame at the hip; CoM 0.24 m above it -->
    <inertial>
      <origin xyz="0 0 0.24" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="1.33" ixy="0" ixz="0" iyy="1.33" iyz="0" izz="0.0133"/>
    </inertial>
  </link>
  <joint name="hip_frame" type="fixed">
    <parent link="torso"/>
    <child link="hip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="hip"/>
  <joint name="torso_top_frame" type="fixed">
    <parent link="torso"/>
    <child link="torso_top"/>
    <origin xyz="0 0 0.625" rpy="0 0 0"/>
  </joint>
  <link name="torso_top"/>
  <joint name="swing_hip" type="revolute">
    <parent link="torso"/>
    <child link="swing_femur"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>
  <link name="swing_femur">  <!-- frame at the hip, knee 0.4 m below -->
    <inertial>
      <origin xyz="0 0 -0.11" rpy="0 0 0"/>
      <mass value="6.8"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="0.47" iyz="0" izz="0.0047"/>
    </inertial>
  </link>
  <joint name="swing_knee" type="revolute">
    <parent link="swing_femur"/>
    <child link="swing_tibia"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>
  </joint>
  <link name="swing_tibia">  <!-- frame at the knee, foot 0.4 m below -->
    <inertial>
      <origin xyz="0 0 -0.24" rpy="0 0 0"/>
      <mass value="3.2"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="swing_foot_frame" type="fixed">
    <parent link="swing_tibia"/>
    <child link="swing_foot"/>
    <origin xyz="0 0 -0.4" rpy="0 0 0"/>
  </joint>
  <link name="swing_foot"/>
</robot>
