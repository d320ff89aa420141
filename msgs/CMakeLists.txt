cmake_minimum_required(VERSION 3.8)
project(dumpsim_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/GrainStates.msg"
  "msg/FluidSamples.msg"
  "msg/FluidField.msg"
  "msg/Hello.msg"
  "msg/Finish.msg"
  "msg/Checkpoint.msg"
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
