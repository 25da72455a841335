<?xml version="1.0"?>
<!-- A 7-link planar arm: 7 revolute joints about z, links of 0.25 m along x
     (reach 1.75 m), moving in the xy plane. Closed form:
     x = sum_i L cos(q_1+...+q_i), y = sum_i L sin(q_1+...+q_i). -->
<robot name="planar7">
  <link name="base_link"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="link3"/>
  <link name="link4"/>
  <link name="link5"/>
  <link name="link6"/>
  <link name="link7"/>
  <link name="tool"/>
  <joint name="joint1" type="revolute">
    <origin xyz="0.0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="100" velocity="10"/>
  </joint>
  <joint name="joint2" type="revolute">
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="100" velocity="10"/>
  </joint>
  <joint name="joint3" type="revolute">
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <parent link="link2"/>
    <child link="link3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="100" velocity="10"/>
  </joint>
  <joint name="joint4" type="revolute">
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <parent link="link3"/>
    <child link="link4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="100" velocity="10"/>
  </joint>
  <joint name="joint5" type="revolute">
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <parent link="link4"/>
    <child link="link5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="100" velocity="10"/>
  </joint>
  <joint name="joint6" type="revolute">
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <parent link="link5"/>
    <child link="link6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="100" velocity="10"/>
  </joint>
  <joint name="joint7" type="revolute">
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <parent link="link6"/>
    <child link="link7"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9" upper="2.9" effort="100" velocity="10"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <parent link="link7"/>
    <child link="tool"/>
  </joint>
</robot>
