<?xml version="1.0"?>
<package format="2">
  <name>drake_coop</name>
  <version>0.1.0</version>
  <description>Models of the cooperative manipulation cell: a human-sized 6-DOF arm, the rigid ball, the environment surface.</description>
  <maintainer email="drake-coop@example.org">drake_coop</maintainer>
  <license>BSD-3-Clause</license>
</package>
