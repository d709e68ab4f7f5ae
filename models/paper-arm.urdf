<?xml version="1.0"?>
<!-- The paper's 3-DoF planar arm as URDF (same data as paper-arm.toml). The base plate and the
     gripper hang on fixed joints: the loader merges them (base: into the world; gripper: into
     link 3, whose inertial data here are split between link3 and gripper to exercise the merge). -->
<robot name="paper-arm">
  <link name="world"/>
  <link name="base_plate"/>
  <joint name="base_mount" type="fixed">
    <parent link="world"/><child link="base_plate"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.075 0 0" rpy="0 0 0"/><mass value="0.18"/>
      <inertia ixx="0.00481" ixy="0" ixz="0" iyy="0.0481" iyz="0" izz="0.0481"/></inertial>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_plate"/><child link="link1"/>
    <origin xyz="0 0 0.10" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="1.18" velocity="1.4137"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.05 0 0" rpy="0 0 0"/><mass value="0.13"/>
      <inertia ixx="0.00139" ixy="0" ixz="0" iyy="0.0139" iyz="0" izz="0.0139"/></inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.15 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="1.18" velocity="0.0698"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0.04 0 0" rpy="0 0 0"/><mass value="0.12"/>
      <inertia ixx="0.0016" ixy="0" ixz="0" iyy="0.0159592" iyz="0" izz="0.0159592"/></inertial>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="1.18" velocity="1.8850"/>
  </joint>
  <link name="gripper">
    <inertial><origin xyz="0.074 0 0" rpy="0 0 0"/><mass value="0.05"/>
      <inertia ixx="0.00069" ixy="0" ixz="0" iyy="0.0069" iyz="0" izz="0.0069"/></inertial>
  </link>
  <joint name="gripper_mount" type="fixed">
    <parent link="link3"/><child link="gripper"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
  <joint name="tool_point" type="fixed">
    <parent link="gripper"/><child link="tool"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
