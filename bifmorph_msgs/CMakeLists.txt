cmake_minimum_required(VERSION 3.8)
project(bifmorph_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)

set(msg_files
  "msg/SensorSample.msg"
  "msg/SensorTrace.msg"
  "msg/FeedbackGains.msg"
  "msg/LoopLease.msg"
  "msg/ActuatorCommand.msg"
  "msg/PlantStatus.msg"
  "msg/DeflectionShape.msg"
  "msg/SchedulerStatus.msg"
  "msg/BoundaryPoint.msg"
  "msg/DamageRegion.msg"
  "msg/DamageEstimate.msg"
  "msg/FoundDamage.msg"
  "msg/DamageMap.msg"
)

set(srv_files
  "srv/StartSweep.srv"
  "srv/StopSweep.srv"
  "srv/ResetSweep.srv"
  "srv/SetDamageScenario.srv"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  ${srv_files}
  DEPENDENCIES builtin_interfaces std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
