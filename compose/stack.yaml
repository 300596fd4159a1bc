# The stack: every process, how it starts, and the edges between them (checked against
# schemas/registry.py by the tests). `iqa up` turns this into a supervisord configuration.
format: memorial-iqa/stack
version: 1
processes:
  router:
    module: bus.router_main
    priority: 10
  sim_bridge:
    module: services.sim_bridge
    priority: 20
    publishes: [scan_front, scan_rear, camera/color/image_raw, camera/depth/image_raw,
                camera/labels/image_raw, camera/camera_info, joint_states, tf, tf_static, clock,
                robot_description, sim/scene, sim/truth, status]
    serves: [sim/reset, sim/step, base/follow_path, arm/follow_joint_trajectory, gripper/command,
             gripper/door_grasp]
  perception:
    module: services.perception
    priority: 30
    publishes: [perception/detections, status]
    subscribes: [camera/color/image_raw, camera/labels/image_raw, camera/depth/image_raw, camera/camera_info, odom,
                 tf, tf_static, clock]
  mapping:
    module: services.mapping
    priority: 30
    publishes: [odom, tf, map/occupancy, map/semantic, map/memorial, status]
    subscribes: [scan_front, scan_rear, tf_static, camera/depth/image_raw, camera/camera_info,
                 perception/detections, clock]
    serves: [map/get, mapping/begin_task, mapping/finish_task, mapping/wait_integrated]
  planner:
    module: services.planner
    priority: 40
    publishes: [status]
    subscribes: [odom, tf, clock]
    serves: [qa/ask]
    calls: [mapping/begin_task, mapping/finish_task, mapping/wait_integrated, map/get, sim/step,
            base/follow_path, manipulation/primitive]
  manipulation:
    module: services.manipulation
    priority: 40
    publishes: [status]
    subscribes: [odom, tf, joint_states, clock]
    serves: [manipulation/primitive]
    calls: [arm/follow_joint_trajectory, gripper/command, gripper/door_grasp]
