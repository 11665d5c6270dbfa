<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- The ROS 2 interface package of the messages aeroswarm's nodes send that ROS has no type
     for. Copy or link this folder into a colcon workspace's src/ and `colcon build`; the nodes
     themselves need nothing of ROS (crates/ros2/tests/interface_package.rs checks these files
     against the types the nodes send). -->
<package format="3">
  <name>aeroswarm</name>
  <version>0.1.0</version>
  <description>Messages of the aeroswarm swarm nodes: TwistArray (every drone's cmd_vel in one message, /swarm/cmd_vel) and SwarmTask (CBBA task awards, /swarm/task).</description>
  <maintainer email="aeroswarm@example.invalid">aeroswarm developers</maintainer>
  <license>MIT OR Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>geometry_msgs</depend>
  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
