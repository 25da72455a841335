<?xml version="1.0"?>
<!-- KUKA LWR 4(+), kinematics only, from the published parameters:
     shoulder (axis A2) 0.3105 m above the base (DH d1), elbow (A4) 0.4 m further (d3),
     wrist (A6) 0.39 m further (d5), flange 0.078 m after A6 (d7). Axes alternate
     z / y as on the robot. Limits: +-170 deg (A1, A3, A5, A7), +-120 deg (A2, A4, A6);
     velocity limits 110, 110, 128, 128, 204, 184, 184 deg/s (LWR 4+ data sheet).
     In the zero posture the arm points straight up; the flange is at z = 1.1785 m. -->
<robot name="kuka_lwr4">
  <link name="base_link"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="link3"/>
  <link name="link4"/>
  <link name="link5"/>
  <link name="link6"/>
  <link name="link7"/>
  <link name="flange"/>
  <joint name="a1" type="revolute">
    <origin xyz="0 0 0.11" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="176" velocity="1.92"/>
  </joint>
  <joint name="a2" type="revolute">
    <origin xyz="0 0 0.2005" rpy="0 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.094" upper="2.094" effort="176" velocity="1.92"/>
  </joint>
  <joint name="a3" type="revolute">
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <parent link="link2"/>
    <child link="link3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="176" velocity="2.23"/>
  </joint>
  <joint name="a4" type="revolute">
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <parent link="link3"/>
    <child link="link4"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="176" velocity="2.23"/>
  </joint>
  <joint name="a5" type="revolute">
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <parent link="link4"/>
    <child link="link5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="176" velocity="3.56"/>
  </joint>
  <joint name="a6" type="revolute">
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <parent link="link5"/>
    <child link="link6"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.094" upper="2.094" effort="176" velocity="3.21"/>
  </joint>
  <joint name="a7" type="revolute">
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
    <parent link="link6"/>
    <child link="link7"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="176" velocity="3.21"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link7"/>
    <child link="flange"/>
  </joint>
</robot>
