"""The one registry of every topic and service on the bus, with its ROS 2 type and QoS.

Names here are relative to the robot namespace (`/robot0/scan_front`); nothing else in the
project spells a topic, a service or a type.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Reliability(StrEnum):
    """Whether a stream may lose samples."""

    RELIABLE = "reliable"
    BEST_EFFORT = "best_effort"


class Durability(StrEnum):
    """Whether a late subscriber gets the last samples (rmw_zenoh: an advanced publisher's cache)."""

    VOLATILE = "volatile"
    TRANSIENT_LOCAL = "transient_local"


@dataclass(frozen=True)
class QoS:
    """Quality of service of a topic, mapped onto Zenoh congestion control and caching."""

    reliability: Reliability
    durability: Durability = Durability.VOLATILE
    depth: int = 1

    @property
    def drops_under_congestion(self) -> bool:
        """Sensor streams drop samples rather than block the publisher."""
        return self.reliability is Reliability.BEST_EFFORT


SENSOR = QoS(Reliability.BEST_EFFORT)
RELIABLE = QoS(Reliability.RELIABLE, depth=10)
LATCHED = QoS(Reliability.RELIABLE, Durability.TRANSIENT_LOCAL, depth=1)


@dataclass(frozen=True)
class Topic:
    """A stream: its name under the robot namespace, its ROS 2 type, its QoS and what it carries."""

    name: str
    type: str
    qos: QoS
    doc: str


@dataclass(frozen=True)
class Service:
    """A request/reply service (a Zenoh queryable) with its ROS 2 service type."""

    name: str
    type: str
    doc: str


# The two laser scanners' topics.
SCAN_FRONT = "scan_front"
SCAN_REAR = "scan_rear"
LASER_TOPICS: tuple[str, ...] = (SCAN_FRONT, SCAN_REAR)

# Message types.
LASER_SCAN = "sensor_msgs/msg/LaserScan"
IMAGE = "sensor_msgs/msg/Image"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
JOINT_STATE = "sensor_msgs/msg/JointState"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
CLOCK = "rosgraph_msgs/msg/Clock"
STRING = "std_msgs/msg/String"
SIM_TRUTH = "iqa_msgs/msg/SimTruth"
OBJECT_INSTANCE = "iqa_msgs/msg/ObjectInstance"
SERVICE_STATE = "iqa_msgs/msg/ServiceState"
PATH = "nav_msgs/msg/Path"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
JOINT_TRAJECTORY_POINT = "trajectory_msgs/msg/JointTrajectoryPoint"
TRANSFORM_STAMPED = "geometry_msgs/msg/TransformStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
DETECTION = "iqa_msgs/msg/Detection"
DETECTIONS = "iqa_msgs/msg/Detections"
SEMANTIC_MAP = "iqa_msgs/msg/SemanticMap"
OBJECT_TRACK = "iqa_msgs/msg/ObjectTrack"

# Service types.
RESET_SIM = "iqa_msgs/srv/ResetSim"
STEP_SIM = "iqa_msgs/srv/StepSim"
FOLLOW_PATH = "iqa_msgs/srv/FollowPath"
FOLLOW_JOINT_TRAJECTORY = "iqa_msgs/srv/FollowJointTrajectory"
SET_GRIPPER = "iqa_msgs/srv/SetGripper"
DOOR_GRASP = "iqa_msgs/srv/DoorGrasp"
GET_MAP = "iqa_msgs/srv/GetMap"
BEGIN_TASK = "iqa_msgs/srv/BeginTask"
FINISH_TASK = "iqa_msgs/srv/FinishTask"
WAIT_INTEGRATED = "iqa_msgs/srv/WaitIntegrated"
ARM_PRIMITIVE = "iqa_msgs/srv/ArmPrimitive"
ASK_QUESTION = "iqa_msgs/srv/AskQuestion"

TOPICS: dict[str, Topic] = {
    t.name: t
    for t in (
        Topic(SCAN_FRONT, LASER_SCAN, SENSOR, "front-left laser range finder"),
        Topic(SCAN_REAR, LASER_SCAN, SENSOR, "rear-right laser range finder"),
        Topic("camera/color/image_raw", IMAGE, SENSOR, "wrist camera color, rgb8"),
        Topic("camera/depth/image_raw", IMAGE, SENSOR, "wrist camera depth, 32FC1 metres along z"),
        Topic("camera/labels/image_raw", IMAGE, SENSOR, "wrist camera instance labels, 16UC1"),
        Topic("camera/camera_info", CAMERA_INFO, SENSOR, "wrist camera intrinsics"),
        Topic("joint_states", JOINT_STATE, SENSOR, "arm, gripper and wheel joints"),
        Topic("tf", TF_MESSAGE, SENSOR, "moving frames (odom->base_link, arm links)"),
        Topic("tf_static", TF_MESSAGE, LATCHED, "fixed frames (sensor mounts)"),
        Topic("clock", CLOCK, SENSOR, "simulation time"),
        Topic("robot_description", STRING, LATCHED, "the robot's URDF"),
        Topic("sim/scene", STRING, LATCHED, "sim truth: the loaded scene file (YAML)"),
        Topic("sim/truth", SIM_TRUTH, RELIABLE, "sim truth: robot pose, objects, door angles"),
        Topic("status", SERVICE_STATE, LATCHED, "service states and what they do"),
        Topic("odom", ODOMETRY, RELIABLE, "LiDAR odometry: base_link in odom (pose) and its velocity"),
        Topic("perception/detections", DETECTIONS, RELIABLE, "detections of each camera frame in the map frame"),
        Topic("map/occupancy", OCCUPANCY_GRID, LATCHED, "occupancy grid of this task (log-odds from the scans)"),
        Topic("map/semantic", SEMANTIC_MAP, LATCHED, "live semantic map of this task"),
        Topic("map/memorial", SEMANTIC_MAP, LATCHED, "memorial semantic map of the home"),
    )
}

SERVICES: dict[str, Service] = {
    s.name: s
    for s in (
        Service("sim/reset", RESET_SIM, "load a scene and an arrangement, robot at the dock"),
        Service("sim/step", STEP_SIM, "advance sim time (lockstep mode)"),
        Service("base/follow_path", FOLLOW_PATH, "drive the base along a path"),
        Service("arm/follow_joint_trajectory", FOLLOW_JOINT_TRAJECTORY, "execute an arm trajectory"),
        Service("gripper/command", SET_GRIPPER, "open or close the gripper"),
        Service("gripper/door_grasp", DOOR_GRASP, "grasp or release a door handle"),
        Service("map/get", GET_MAP, "the latest occupancy, semantic or memorial map"),
        Service("mapping/begin_task", BEGIN_TASK, "start a task at the dock: fresh odometry and live maps"),
        Service("mapping/finish_task", FINISH_TASK, "store the task's semantic map in the home's memory"),
        Service("qa/ask", ASK_QUESTION, "answer a question about the room (one episode)"),
        Service("manipulation/primitive", ARM_PRIMITIVE, "scan poses, home, open or close a container door"),
        Service("mapping/wait_integrated", WAIT_INTEGRATED, "sim-time barrier: everything up to a stamp is mapped"),
    )
}

# The processes of the stack: each holds one liveliness token while it is up.
SERVICE_PROCESSES: tuple[str, ...] = ("sim_bridge", "perception", "mapping", "planner", "manipulation")


def topic(name: str) -> Topic:
    """Look up a topic, with a clear error listing the known ones."""
    try:
        return TOPICS[name.strip("/")]
    except KeyError:
        raise KeyError(f"unknown topic {name!r}; known: {', '.join(sorted(TOPICS))}") from None


def service(name: str) -> Service:
    """Look up a service, with a clear error listing the known ones."""
    try:
        return SERVICES[name.strip("/")]
    except KeyError:
        raise KeyError(f"unknown service {name!r}; known: {', '.join(sorted(SERVICES))}") from None


def liveliness_key(domain: int, robot: str, process: str) -> str:
    """Key of a process's liveliness token."""
    return f"@iqa_lv/{domain}/{robot}/{process}"


def liveliness_prefix(domain: int, robot: str) -> str:
    """Key expression matching every process token of one robot."""
    return f"@iqa_lv/{domain}/{robot}/*"
