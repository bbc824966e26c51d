<?xml version="1.0"?>
<robot name="tiny_industrial">
  <link name="base_link"/>
  <link name="l1"/><link name="l2"/><link name="l3"/><link name="tool0"/>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="l1"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 0 1"/><limit lower="-2.9" upper="2.9" velocity="2.0" effort="10"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0"/><axis xyz="0 1 0"/><limit lower="-1.8" upper="1.8" velocity="1.5" effort="10"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" velocity="2.5" effort="10"/></joint>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="tool0"/>
    <origin xyz="0 0 0.25"/><axis xyz="0 1 0"/><limit lower="-2.0" upper="2.0" velocity="3.0" effort="10"/></joint>
</robot>
