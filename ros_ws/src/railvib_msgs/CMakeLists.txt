cmake_minimum_required(VERSION 3.8)
project(railvib_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Defect.msg"
  "msg/VibrationChunk.msg"
  "msg/ForceHistory.msg"
  "msg/WheelRailForce.msg"
  "msg/AxisMetrics.msg"
  "msg/VibrationMetrics.msg"
  "msg/VibrationAlarm.msg"
  "msg/SensorPassageResult.msg"
  "msg/PassageEvent.msg"
  "msg/VibrationPreview.msg"
  "msg/AssessmentPeriod.msg"
  DEPENDENCIES std_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
