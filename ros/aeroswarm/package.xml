<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<!-- The ROS 2 package of aeroswarm's nodes: the messages they send that ROS has no type for,
     the nodes as an executable a stock `ros2 launch` starts, and launch files. Copy or link
     this folder into a colcon workspace's src/ and `colcon build`; the nodes themselves need
     nothing of ROS (crates/ros2/tests/interface_package.rs checks these files against the
     types the nodes send). -->
<package format="3">
  <name>aeroswarm</name>
  <version>0.1.0</version>
  <description>The aeroswarm swarm nodes for ROS 2: their messages TwistArray (every drone's cmd_vel in one message, /swarm/cmd_vel), SwarmTask (tasks offered on /swarm/tasks and CBBA awards on /swarm/task), CbbaConsensus (CBBA's consensus messages, /swarm/cbba) and RelativeMeasurements (robot-to-robot range and bearing, /robot_i/relative), the nodes as the executable aeroswarm_node (a wrapper of the aeroswarm binary), and launch files.</description>
  <maintainer email="aeroswarm@example.invalid">aeroswarm developers</maintainer>
  <license>MIT OR Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
