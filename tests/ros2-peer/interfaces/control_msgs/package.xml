<?xml version="1.0"?>
<!-- control_msgs as far as the FollowJointTrajectory action needs it, in its Jazzy release
     (5.8.0): the field lists of its .msg and .action files (comments left out), from which
     hiroz's code generator computes the types and type hashes its action client uses. -->
<package format="3">
  <name>control_msgs</name>
  <version>5.8.0</version>
  <description>The FollowJointTrajectory action's types</description>
  <maintainer email="none@example.invalid">tellegen tests</maintainer>
  <license>Apache-2.0</license>
</package>
