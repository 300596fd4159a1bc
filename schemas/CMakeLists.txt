# iqa_msgs: the stack's own message and service types as a ROS 2 interface package (colcon build in a ROS 2
# Jazzy workspace); the same .msg/.srv files the Python stack reads (tests/unit/schemas/test_ros_package.py).
cmake_minimum_required(VERSION 3.8)
project(iqa_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(nav_msgs REQUIRED)
find_package(std_msgs REQUIRED)
find_package(trajectory_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/Detection.msg"
  "msg/Detections.msg"
  "msg/ObjectInstance.msg"
  "msg/ObjectTrack.msg"
  "msg/SemanticMap.msg"
  "msg/ServiceState.msg"
  "msg/SimTruth.msg"
  "srv/ArmPrimitive.srv"
  "srv/AskQuestion.srv"
  "srv/BeginTask.srv"
  "srv/DoorGrasp.srv"
  "srv/FinishTask.srv"
  "srv/FollowJointTrajectory.srv"
  "srv/FollowPath.srv"
  "srv/GetMap.srv"
  "srv/GetPlaces.srv"
  "srv/ResetSim.srv"
  "srv/SetGripper.srv"
  "srv/StepSim.srv"
  "srv/WaitIntegrated.srv"
  DEPENDENCIES builtin_interfaces geometry_msgs nav_msgs std_msgs trajectory_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
