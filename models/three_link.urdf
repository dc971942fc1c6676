<?xml version="1.0"?>
<!-- Three-link walker (Grizzle, Abba and Plestan, IEEE TAC 2001): two legs of length
     r = 1 m with a 5 kg point mass at r/2, a 15 kg point mass at the hip, and a torso
     with a 10 kg point mass l = 0.5 m above the hip. Planar, rooted at the stance foot.
     The hip mass is welded to the torso link (link 'hip'). -->
<robot name="three_link">
  <link name="world"/>
  <joint name="stance_pivot" type="revolute">
    <parent link="world"/>
    <child link="stance_leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="0" velocity="20"/>
  </joint>
  <link name="stance_leg">
    <inertial>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="stance_hip" type="revolute">
    <parent link="stance_leg"/>
    <child link="torso"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="0" velocity="20"/>
  </joint>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.5" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="hip_mass_frame" type="fixed">
    <parent link="torso"/>
    <child link="hip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="hip">
    <inertial>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="swing_hip" type="revolute">
    <parent link="torso"/>
    <child link="swing_leg"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="0" velocity="20"/>
  </joint>
  <link name="swing_leg">
    <inertial>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="swing_foot_frame" type="fixed">
    <parent link="swing_leg"/>
    <child link="swing_foot"/>
    <origin xyz="0 0 -1.0" rpy="0 0 0"/>
  </joint>
  <link name="swing_foot"/>
</robot>
