<?xml version="1.0"?>
<!-- A planar five-link walker written as biped URDFs are published: rooted at the torso (a
     floating base above it), two leg chains hanging from the hips 0.1 m to either side, thigh
     and shin frames at their upper joints, no foot links (the contact points are given in
     walker.toml), motors in <transmission> tags. Axes along +y: motion in the x-z plane.
     Torso 8 kg, 0.5 m (CoM 0.2 m above the hip); femur 4 kg, 0.45 m (CoM 0.15 m below the hip);
     tibia 2 kg, 0.45 m (CoM 0.2 m below the knee). Invented for the example: not a real robot. -->
<robot name="walker">
  <link name="base"/>
  <joint name="floating_base" type="floating">
    <parent link="base"/>
    <child link="torso"/>
  </joint>
  <link name="torso">
    <inertial><origin xyz="0 0 0.2" rpy="0 0 0"/><mass value="8.0"/><inertia ixx="0.6" ixy="0" ixz="0" iyy="0.6" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="l_hip" type="revolute">
    <parent link="torso"/>
    <child link="l_thigh"/>
    <origin xyz="0 0.1 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="120" velocity="15"/>
  </joint>
  <link name="l_thigh">
    <inertial><origin xyz="0 0 -0.15" rpy="0 0 0"/><mass value="4.0"/><inertia ixx="0.07" ixy="0" ixz="0" iyy="0.07" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="l_knee" type="revolute">
    <parent link="l_thigh"/>
    <child link="l_shin"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0" effort="120" velocity="15"/>
  </joint>
  <link name="l_shin">
    <inertial><origin xyz="0 0 -0.2" rpy="0 0 0"/><mass value="2.0"/><inertia ixx="0.035" ixy="0" ixz="0" iyy="0.035" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="r_hip" type="revolute">
    <parent link="torso"/>
    <child link="r_thigh"/>
    <origin xyz="0 -0.1 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="120" velocity="15"/>
  </joint>
  <link name="r_thigh">
    <inertial><origin xyz="0 0 -0.15" rpy="0 0 0"/><mass value="4.0"/><inertia ixx="0.07" ixy="0" ixz="0" iyy="0.07" iyz="0" izz="0.01"/></inertial>
  </link>
  <joint name="r_knee" type="revolute">
    <parent link="r_thigh"/>
    <child link="r_shin"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0" effort="120" velocity="15"/>
  </joint>
  <link name="r_shin">
    <inertial><origin xyz="0 0 -0.2" rpy="0 0 0"/><mass value="2.0"/><inertia ixx="0.035" ixy="0" ixz="0" iyy="0.035" iyz="0" izz="0.01"/></inertial>
  </link>
  <transmission name="l_hip_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_hip"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_hip_motor">
      <mechanicalReduction>50</mechanicalReduction>
      <motorInertia>0.00004</motorInertia>
    </actuator>
  </transmission>
  <transmission name="l_knee_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="l_knee"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="l_knee_motor">
      <mechanicalReduction>50</mechanicalReduction>
      <motorInertia>0.00004</motorInertia>
    </actuator>
  </transmission>
  <transmission name="r_hip_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="r_hip"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="r_hip_motor">
      <mechanicalReduction>50</mechanicalReduction>
      <motorInertia>0.00004</motorInertia>
    </actuator>
  </transmission>
  <transmission name="r_knee_transmission">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="r_knee"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="r_knee_motor">
      <mechanicalReduction>50</mechanicalReduction>
      <motorInertia>0.00004</motorInertia>
    </actuator>
  </transmission>
</robot>
