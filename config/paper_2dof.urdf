<?xml version="1.0"?>
<!-- The 2-DOF manipulator of Badoiu, fig. 2, moving in the horizontal plane O0x0y0.
     Paper data: l1 = O1O2 = 0.5 m, l2 = O2Os = 0.3 m, x_C1 = 0.25 m, x_C2 = 0.15 m,
     m1 = 2.8 kg, m2 = 1.15 kg, m_s = 0.5 kg, I_z1 = 0.06, I_z2 = 0.01, I_zs = 0.623e-4 kg m^2
     (about z through each centre of mass, axes parallel to the link frames).
     The motor inertias I_m1 = 1.8e-2 and I_m2 = 4.7605e-2 kg m^2 are not URDF data: they are the
     motor_inertias parameter in paper_2dof.yaml.
     The paper gives only I_z: ixx and iyy below are placeholders (a slender bar) chosen to make
     each tensor physical; rotation about parallel z axes never uses them.
     Joint limits are not in the paper: they are generous bounds for the demo, not sizing data. -->
<robot name="paper_2dof">
  <link name="base_link"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="30.0" velocity="5.0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.8"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.06"/>
    </inertial>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265358979" upper="3.14159265358979" effort="30.0" velocity="5.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="1.15"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>

  <!-- The manipulated object, rigidly held at O_s: folded into link2 by the model. -->
  <joint name="payload_joint" type="fixed">
    <parent link="link2"/>
    <child link="payload"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
  </joint>

  <link name="payload">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.623e-4" ixy="0" ixz="0" iyy="0.623e-4" iyz="0" izz="0.623e-4"/>
    </inertial>
  </link>
</robot>
