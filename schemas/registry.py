"""The one registry of every topic and service on the bus, with its ROS 2 type and QoS.

Names here are relative to the robot namespace (`/robot0/scan_front`); nothing else in the
project spells a topic, a service or a type. Each topic names the roles that may read and publish it,
each service the roles that may call and serve it (publishing and serving are the stack's alone unless an
entry says otherwise): the router's access control is generated from these, so a new entry is open to
nobody but the stack until it says so.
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


class Role(StrEnum):
    """Who is on the bus: the stack's own processes, or a remote user with a narrower role."""

    ROBOT = "robot"  # the stack's processes: publish, serve and call everything
    OPERATOR = "operator"  # a remote user who asks questions and reads every stream
    VIEWER = "viewer"  # a remote user who only watches maps, status, poses and sensor streams


REMOTE_ROLES: tuple[Role, ...] = (Role.OPERATOR, Role.VIEWER)
EVERYONE = frozenset(Role)
OPERATORS = frozenset({Role.ROBOT, Role.OPERATOR})
STACK_ONLY = frozenset({Role.ROBOT})


def _check_roles(entry: str, roles: frozenset[Role]) -> None:
    """Every entry is the stack's own; a role set without the robot is a mistake in this file."""
    if Role.ROBOT not in roles or not roles <= EVERYONE:
        raise ValueError(f"{entry}: roles must include robot and name only {', '.join(Role)}; got {sorted(roles)}")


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
    """A stream: its name, ROS 2 type, QoS, what it carries, who may read it and who may publish on it."""

    name: str
    type: str
    qos: QoS
    doc: str
    readers: frozenset[Role]
    writers: frozenset[Role] = STACK_ONLY

    def __post_init__(self) -> None:
        _check_roles(f"topic {self.name} readers", self.readers)
        _check_roles(f"topic {self.name} writers", self.writers)


@dataclass(frozen=True)
class Service:
    """A request/reply service (a Zenoh queryable): its ROS 2 type, who may call it and who may serve it."""

    name: str
    type: str
    doc: str
    callers: frozenset[Role]
    servers: frozenset[Role] = STACK_ONLY

    def __post_init__(self) -> None:
        _check_roles(f"service {self.name} callers", self.callers)
        _check_roles(f"service {self.name} servers", self.servers)


class TopicName(StrEnum):
    """Every topic's name: code names a topic through these, never by its string."""

    SCAN_FRONT = "scan_front"
    SCAN_REAR = "scan_rear"
    CAMERA_COLOR = "camera/color/image_raw"
    CAMERA_DEPTH = "camera/depth/image_raw"
    CAMERA_LABELS = "camera/labels/image_raw"
    CAMERA_INFO = "camera/camera_info"
    JOINT_STATES = "joint_states"
    TF = "tf"
    TF_STATIC = "tf_static"
    CLOCK = "clock"
    ROBOT_DESCRIPTION = "robot_description"
    SIM_SCENE = "sim/scene"
    SIM_TRUTH = "sim/truth"
    STATUS = "status"
    ODOM = "odom"
    DETECTIONS = "perception/detections"
    MAP_OCCUPANCY = "map/occupancy"
    MAP_SEMANTIC = "map/semantic"
    MAP_MEMORIAL = "map/memorial"


class ServiceName(StrEnum):
    """Every service's name: code names a service through these, never by its string."""

    SIM_RESET = "sim/reset"
    SIM_STEP = "sim/step"
    FOLLOW_PATH = "base/follow_path"
    FOLLOW_JOINT_TRAJECTORY = "arm/follow_joint_trajectory"
    GRIPPER_COMMAND = "gripper/command"
    DOOR_GRASP = "gripper/door_grasp"
    MAP_GET = "map/get"
    BEGIN_TASK = "mapping/begin_task"
    FINISH_TASK = "mapping/finish_task"
    GET_PLACES = "mapping/get_places"
    WAIT_INTEGRATED = "mapping/wait_integrated"
    ASK = "qa/ask"
    ARM_PRIMITIVE = "manipulation/primitive"


# The two laser scanners' topics.
LASER_TOPICS: tuple[TopicName, ...] = (TopicName.SCAN_FRONT, TopicName.SCAN_REAR)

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
GET_PLACES = "iqa_msgs/srv/GetPlaces"
WAIT_INTEGRATED = "iqa_msgs/srv/WaitIntegrated"
ARM_PRIMITIVE = "iqa_msgs/srv/ArmPrimitive"
ASK_QUESTION = "iqa_msgs/srv/AskQuestion"

TOPICS: dict[str, Topic] = {
    t.name: t
    for t in (
        Topic(TopicName.SCAN_FRONT, LASER_SCAN, SENSOR, "front-left laser range finder", EVERYONE),
        Topic(TopicName.SCAN_REAR, LASER_SCAN, SENSOR, "rear-right laser range finder", EVERYONE),
        Topic(TopicName.CAMERA_COLOR, IMAGE, SENSOR, "wrist camera color, rgb8", EVERYONE),
        Topic(TopicName.CAMERA_DEPTH, IMAGE, SENSOR, "wrist camera depth, 32FC1 metres along z", EVERYONE),
        Topic(TopicName.CAMERA_LABELS, IMAGE, SENSOR, "wrist camera instance labels, 16UC1", EVERYONE),
        Topic(TopicName.CAMERA_INFO, CAMERA_INFO, SENSOR, "wrist camera intrinsics", EVERYONE),
        Topic(TopicName.JOINT_STATES, JOINT_STATE, SENSOR, "arm, gripper and wheel joints", EVERYONE),
        Topic(TopicName.TF, TF_MESSAGE, SENSOR, "moving frames (odom->base_link, arm links)", EVERYONE),
        Topic(TopicName.TF_STATIC, TF_MESSAGE, LATCHED, "fixed frames (sensor mounts)", EVERYONE),
        Topic(TopicName.CLOCK, CLOCK, SENSOR, "simulation time", EVERYONE),
        Topic(TopicName.ROBOT_DESCRIPTION, STRING, LATCHED, "the robot's URDF", EVERYONE),
        Topic(TopicName.SIM_SCENE, STRING, LATCHED, "sim truth: the loaded scene file (YAML)", OPERATORS),
        Topic(TopicName.SIM_TRUTH, SIM_TRUTH, RELIABLE, "sim truth: robot pose, objects, door angles", OPERATORS),
        Topic(TopicName.STATUS, SERVICE_STATE, LATCHED, "service states and what they do", EVERYONE),
        Topic(TopicName.ODOM, ODOMETRY, RELIABLE, "LiDAR odometry: base_link in odom, and its velocity", EVERYONE),
        Topic(TopicName.DETECTIONS, DETECTIONS, RELIABLE, "each camera frame's detections, map frame", OPERATORS),
        Topic(TopicName.MAP_OCCUPANCY, OCCUPANCY_GRID, LATCHED, "this task's occupancy grid (scan log-odds)", EVERYONE),
        Topic(TopicName.MAP_SEMANTIC, SEMANTIC_MAP, LATCHED, "live semantic map of this task", EVERYONE),
        Topic(TopicName.MAP_MEMORIAL, SEMANTIC_MAP, LATCHED, "memorial semantic map of the home", EVERYONE),
    )
}

SERVICES: dict[str, Service] = {
    s.name: s
    for s in (
        Service(ServiceName.SIM_RESET, RESET_SIM, "load a scene and an arrangement, robot at the dock", STACK_ONLY),
        Service(ServiceName.SIM_STEP, STEP_SIM, "advance sim time (lockstep mode)", STACK_ONLY),
        Service(ServiceName.FOLLOW_PATH, FOLLOW_PATH, "drive the base along a path", STACK_ONLY),
        Service(ServiceName.FOLLOW_JOINT_TRAJECTORY, FOLLOW_JOINT_TRAJECTORY, "execute an arm trajectory", STACK_ONLY),
        Service(ServiceName.GRIPPER_COMMAND, SET_GRIPPER, "open or close the gripper", STACK_ONLY),
        Service(ServiceName.DOOR_GRASP, DOOR_GRASP, "grasp or release a door handle", STACK_ONLY),
        Service(ServiceName.MAP_GET, GET_MAP, "the latest occupancy, semantic or memorial map", STACK_ONLY),
        Service(ServiceName.BEGIN_TASK, BEGIN_TASK, "start a task at the dock: new odometry, maps", STACK_ONLY),
        Service(ServiceName.FINISH_TASK, FINISH_TASK, "store the task's semantic map in the home's memory", STACK_ONLY),
        Service(ServiceName.GET_PLACES, GET_PLACES, "where the home's tasks looked, and what they found", STACK_ONLY),
        Service(ServiceName.ASK, ASK_QUESTION, "answer a question about the room (one episode)", OPERATORS),
        Service(ServiceName.ARM_PRIMITIVE, ARM_PRIMITIVE, "scan poses, home, open/close a container door", STACK_ONLY),
        Service(ServiceName.WAIT_INTEGRATED, WAIT_INTEGRATED, "sim-time barrier: all up to a stamp mapped", STACK_ONLY),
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
