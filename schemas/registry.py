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

# Service types.
RESET_SIM = "iqa_msgs/srv/ResetSim"
STEP_SIM = "iqa_msgs/srv/StepSim"
FOLLOW_PATH = "iqa_msgs/srv/FollowPath"
FOLLOW_JOINT_TRAJECTORY = "iqa_msgs/srv/FollowJointTrajectory"
SET_GRIPPER = "iqa_msgs/srv/SetGripper"
DOOR_GRASP = "iqa_msgs/srv/DoorGrasp"

TOPICS: dict[str, Topic] = {
    t.name: t
    for t in (
        Topic("scan_front", LASER_SCAN, SENSOR, "front-left laser range finder"),
        Topic("scan_rear", LASER_SCAN, SENSOR, "rear-right laser range finder"),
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
