cmake_minimum_required(VERSION 3.8)
project(aeroswarm)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/CbbaConsensus.msg"
  "msg/RelativeMeasurement.msg"
  "msg/RelativeMeasurements.msg"
  "msg/SwarmTask.msg"
  "msg/TwistArray.msg"
  DEPENDENCIES builtin_interfaces geometry_msgs std_msgs
)

# The nodes as this package's executable, and the launch files that start them.
install(PROGRAMS scripts/aeroswarm_node DESTINATION lib/${PROJECT_NAME})
install(DIRECTORY launch DESTINATION share/${PROJECT_NAME})

ament_export_dependencies(rosidl_default_runtime)
ament_package()
