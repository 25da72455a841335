<?xml version="1.0"?>
<!-- Barrett WAM, 7 DOF, kinematics only, from Barrett's published DH table
     (WAM Arm User's Manual, "7-DOF WAM frame parameters", Spong convention
     T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)):
       i:     1     2     3      4      5     6     7
       a:     0     0     0.045 -0.045  0     0     0
       alpha: -pi/2 pi/2 -pi/2   pi/2  -pi/2  pi/2  0
       d:     0     0     0.55   0      0.3   0     0.06
     Joint i rotates about z_(i-1); the fixed part Tz(d_i) Tx(a_i) Rx(alpha_i) of row i is
     the origin of joint i+1 (xyz = "a_i 0 d_i", rpy = "alpha_i 0 0"), the last one the tool.
     Joint limits from the manual's joint-limit table; the velocity limits are nominal
     values (the manual gives none in that table). -->
<robot name="barrett_wam">
  <link name="base_link"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="link3"/>
  <link name="link4"/>
  <link name="link5"/>
  <link name="link6"/>
  <link name="link7"/>
  <link name="tool"/>
  <joint name="j1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="50" velocity="2.0"/>
  </joint>
  <joint name="j2" type="revolute">
    <origin xyz="0 0 0" rpy="-1.570796326794897 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0" upper="2.0" effort="50" velocity="2.0"/>
  </joint>
  <joint name="j3" type="revolute">
    <origin xyz="0 0 0" rpy="1.570796326794897 0 0"/>
    <parent link="link2"/>
    <child link="link3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="50" velocity="4.0"/>
  </joint>
  <joint name="j4" type="revolute">
    <origin xyz="0.045 0 0.55" rpy="-1.570796326794897 0 0"/>
    <parent link="link3"/>
    <child link="link4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.9" upper="3.1" effort="50" velocity="4.0"/>
  </joint>
  <joint name="j5" type="revolute">
    <origin xyz="-0.045 0 0" rpy="1.570796326794897 0 0"/>
    <parent link="link4"/>
    <child link="link5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.76" upper="1.24" effort="50" velocity="6.0"/>
  </joint>
  <joint name="j6" type="revolute">
    <origin xyz="0 0 0.3" rpy="-1.570796326794897 0 0"/>
    <parent link="link5"/>
    <child link="link6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" effort="50" velocity="6.0"/>
  </joint>
  <joint name="j7" type="revolute">
    <origin xyz="0 0 0" rpy="1.570796326794897 0 0"/>
    <parent link="link6"/>
    <child link="link7"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="50" velocity="12.0"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <parent link="link7"/>
    <child link="tool"/>
  </joint>
</robot>
