"""Robot description: parameters, the arm's Denavit–Hartenberg table, URDF generation, DH kinematics.

The arm is described by a **modified (Craig) Denavit–Hartenberg** table. Row i holds
(a_{i-1}, alpha_{i-1}, d_i, theta_offset_i) and the link transform is

    T_{i-1,i} = RotX(alpha_{i-1}) · TransX(a_{i-1}) · RotZ(q_i + theta_offset_i) · TransZ(d_i).

Each row maps one-to-one onto a URDF joint origin (the constant part, everything but
RotZ(q_i)) with the joint axis on +z, so the URDF and the table agree exactly. The tool
frame `ee_link` sits at `tool_length` along z of the last arm link (between the fingertips).

Regenerate the packaged URDF with `python -m world.robot > world/robot.urdf`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

BASE_LINK = "base_link"
ODOM_LINK = "odom"
BASE_JOINT = "base_joint"
ARM_BASE_LINK = "arm_base_link"
EE_LINK = "ee_link"
CAMERA_LINK = "camera_link"
CAMERA_OPTICAL_FRAME = "camera_optical_frame"
LASER_FRONT_LINK = "laser_front_link"
LASER_REAR_LINK = "laser_rear_link"

ARM_JOINTS: tuple[str, ...] = tuple(f"arm_joint_{i}" for i in range(1, 7))
ARM_LINKS: tuple[str, ...] = tuple(f"arm_link_{i}" for i in range(1, 7))
FINGER_JOINTS: tuple[str, ...] = ("finger_left_joint", "finger_right_joint")
FINGER_LINKS: tuple[str, ...] = ("finger_left_link", "finger_right_link")
WHEEL_JOINTS: tuple[str, ...] = ("left_wheel_joint", "right_wheel_joint")
WHEEL_LINKS: tuple[str, ...] = ("left_wheel_link", "right_wheel_link")
CASTER_LINKS: tuple[str, ...] = ("caster_front_link", "caster_rear_link")

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class DHRow:
    """One modified-DH row: a_{i-1}, alpha_{i-1} (about the previous x), d_i, theta offset of q_i."""

    a: float
    alpha: float
    d: float
    theta_offset: float = 0.0


ARM_DH: tuple[DHRow, ...] = (
    DHRow(a=0.0, alpha=0.0, d=0.10),  # 1 shoulder pan (vertical axis)
    DHRow(a=0.0, alpha=math.pi / 2, d=0.0),  # 2 shoulder lift (horizontal axis)
    DHRow(a=0.425, alpha=0.0, d=0.0),  # 3 elbow (upper arm 0.425 m)
    DHRow(a=0.392, alpha=0.0, d=0.11),  # 4 wrist 1 (forearm 0.392 m, lateral offset 0.11 m)
    DHRow(a=0.0, alpha=math.pi / 2, d=0.10),  # 5 wrist 2
    DHRow(a=0.0, alpha=-math.pi / 2, d=0.09),  # 6 wrist 3 (flange 0.09 m)
)

ARM_LOWER: tuple[float, ...] = (-TWO_PI, -2.0, -2.8, -TWO_PI, -TWO_PI, -TWO_PI)
ARM_UPPER: tuple[float, ...] = (TWO_PI, 2.8, 2.8, TWO_PI, TWO_PI, TWO_PI)
ARM_EFFORT: tuple[float, ...] = (150.0, 150.0, 100.0, 28.0, 28.0, 28.0)
ARM_VELOCITY: tuple[float, ...] = (2.0, 2.0, 2.5, 3.0, 3.0, 3.0)
ARM_MASS: tuple[float, ...] = (2.5, 3.0, 2.0, 0.9, 0.9, 0.6)
ARM_RADIUS: tuple[float, ...] = (0.06, 0.05, 0.045, 0.04, 0.04, 0.035)

# Bent home pose, elbow up: tool and camera look straight forward (+x), camera upright, fingers
# opening left-right.
# q2 + q3 + q4 = 0 keeps the tool axis horizontal; the tool point is 0.63 m ahead of and 0.11 m above
# arm_base_link, with the manipulability well away from zero.
ARM_HOME: tuple[float, ...] = (0.0, 1.2, -2.0, 0.8, -math.pi / 2, -math.pi / 2)
# Elbow-down branch with the same forward-looking tool (q2 + q3 + q4 = pi, wrist flipped): the IK seed
# for high targets (about 1.3-1.5 m) that the local solver does not reach from ARM_HOME.
ARM_HIGH: tuple[float, ...] = (0.0, 0.5, 1.2, math.pi - 1.7, math.pi / 2, math.pi / 2)
ARM_SEEDS: tuple[tuple[float, ...], ...] = (ARM_HOME, ARM_HIGH)
# Folded close to the mast with the same forward-looking tool (tool 0.42 m ahead of the base center instead
# of 0.73 m): the posture the robot drives and rests in, so that turning near counters and open doors does
# not sweep the hand into them.
ARM_TUCK: tuple[float, ...] = (0.0, 1.9, -2.75, 0.85, -math.pi / 2, -math.pi / 2)


@dataclass(frozen=True)
class RobotParams:
    """Geometric and inertial parameters of the mobile manipulator (SI units)."""

    base_length: float = 0.55
    base_width: float = 0.45
    base_height: float = 0.30
    base_clearance: float = 0.05
    base_mass: float = 40.0
    mast_size: float = 0.14
    mast_x: float = 0.10
    mast_top: float = 0.70
    mast_mass: float = 5.0
    wheel_radius: float = 0.08
    wheel_width: float = 0.04
    wheel_track: float = 0.40
    wheel_mass: float = 1.0
    caster_radius: float = 0.03
    caster_x: float = 0.22
    laser_height: float = 0.20
    laser_radius: float = 0.03
    laser_length: float = 0.04
    dh: tuple[DHRow, ...] = field(default=ARM_DH)
    arm_lower: tuple[float, ...] = ARM_LOWER
    arm_upper: tuple[float, ...] = ARM_UPPER
    arm_effort: tuple[float, ...] = ARM_EFFORT
    arm_velocity: tuple[float, ...] = ARM_VELOCITY
    arm_mass: tuple[float, ...] = ARM_MASS
    arm_radius: tuple[float, ...] = ARM_RADIUS
    palm_length: float = 0.07
    palm_size: tuple[float, float] = (0.06, 0.12)
    palm_mass: float = 0.4
    finger_length: float = 0.06
    finger_size: tuple[float, float] = (0.02, 0.01)
    finger_mass: float = 0.05
    finger_max: float = 0.05
    finger_effort: float = 40.0
    finger_velocity: float = 0.1
    tool_length: float = 0.11
    camera_offset: float = 0.065
    camera_size: tuple[float, float, float] = (0.03, 0.08, 0.025)

    @property
    def shoulder_height(self) -> float:
        """Height of the shoulder-lift axis above the floor."""
        return self.mast_top + self.dh[0].d

    @property
    def footprint_radius(self) -> float:
        """Radius of the circle around the base's rectangular footprint (half its diagonal)."""
        return 0.5 * math.hypot(self.base_length, self.base_width)


ROBOT_RADIUS = RobotParams().footprint_radius  # the planar clearance of the default robot's base


# --------------------------------------------------------------------------- transforms


def rot_x(a: float) -> np.ndarray:
    """4x4 rotation about x."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a: float) -> np.ndarray:
    """4x4 rotation about z."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float, y: float, z: float) -> np.ndarray:
    """4x4 translation."""
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """4x4 rotation of URDF roll-pitch-yaw (Rz(yaw) Ry(pitch) Rx(roll))."""
    cp, sp = math.cos(pitch), math.sin(pitch)
    ry = np.array([[cp, 0, sp, 0], [0, 1, 0, 0], [-sp, 0, cp, 0], [0, 0, 0, 1.0]])
    return rot_z(yaw) @ ry @ rot_x(roll)


def matrix_to_rpy(R: np.ndarray) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw of a rotation matrix (yaw = 0 at gimbal lock)."""
    cy = math.hypot(R[0, 0], R[1, 0])
    if cy > 1e-12:
        return (math.atan2(R[2, 1], R[2, 2]), math.atan2(-R[2, 0], cy), math.atan2(R[1, 0], R[0, 0]))
    return (math.atan2(-R[1, 2], R[1, 1]), math.atan2(-R[2, 0], cy), 0.0)


def dh_link_transform(row: DHRow, q: float) -> np.ndarray:
    """Modified-DH transform of one link for joint angle q."""
    return rot_x(row.alpha) @ trans(row.a, 0.0, 0.0) @ rot_z(q + row.theta_offset) @ trans(0.0, 0.0, row.d)


def dh_joint_origin(row: DHRow) -> np.ndarray:
    """Constant joint-origin transform of a modified-DH row (the link transform at q = 0)."""
    return dh_link_transform(row, 0.0)


def T_tool(params: RobotParams) -> np.ndarray:
    """ee_link in the last arm link."""
    return trans(0.0, 0.0, params.tool_length)


def dh_forward(q: np.ndarray, params: RobotParams | None = None) -> np.ndarray:
    """4x4 pose of ee_link in arm_base_link from the DH table only."""
    params = params or RobotParams()
    T = np.eye(4)
    for row, qi in zip(params.dh, np.asarray(q, dtype=float), strict=True):
        T = T @ dh_link_transform(row, float(qi))
    return T @ T_tool(params)


def T_base_arm(params: RobotParams | None = None) -> np.ndarray:
    """arm_base_link in base_link (top of the mast)."""
    params = params or RobotParams()
    return trans(params.mast_x, 0.0, params.mast_top)


def T_world_base(x: float, y: float, yaw: float) -> np.ndarray:
    """base_link in the world for a planar base pose."""
    return trans(x, y, 0.0) @ rot_z(yaw)


def T_link6_camera(params: RobotParams | None = None) -> np.ndarray:
    """camera_link in the last arm link: x along the tool axis, z toward -x of the link."""
    params = params or RobotParams()
    T = trans(-params.camera_offset, 0.0, params.palm_length)
    T[:3, :3] = [[0, 0, -1], [0, 1, 0], [1, 0, 0]]
    return T


T_CAMERA_OPTICAL = rpy_matrix(-math.pi / 2, 0.0, -math.pi / 2)


def camera_in_base(q: np.ndarray, params: RobotParams | None = None) -> np.ndarray:
    """Optical camera frame in base_link for arm angles q, from the DH table."""
    params = params or RobotParams()
    return (T_base_arm(params) @ dh_forward(np.asarray(q, dtype=float), params) @ np.linalg.inv(T_tool(params))
            @ T_link6_camera(params) @ T_CAMERA_OPTICAL)


# --------------------------------------------------------------------------- URDF text


def _num(v: float) -> str:
    """Shortest exact text of a float, tiny values snapped to zero."""
    v = 0.0 if abs(v) < 1e-15 else float(v)
    return repr(v + 0.0)


def _vec(vs: tuple[float, ...] | list[float] | np.ndarray) -> str:
    """Space-separated numbers."""
    return " ".join(_num(v) for v in vs)


def _origin(T: np.ndarray) -> str:
    """URDF <origin> of a 4x4 transform."""
    return f'<origin xyz="{_vec(T[:3, 3])}" rpy="{_vec(matrix_to_rpy(T[:3, :3]))}"/>'


def _xyz_rpy(xyz: tuple[float, float, float], rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> str:
    """URDF <origin> from xyz and rpy."""
    return f'<origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>'


def _box(size: tuple[float, float, float]) -> str:
    """URDF box geometry."""
    return f'<box size="{_vec(size)}"/>'


def _cyl(radius: float, length: float) -> str:
    """URDF cylinder geometry (along local z)."""
    return f'<cylinder radius="{_num(radius)}" length="{_num(length)}"/>'


def _sphere(radius: float) -> str:
    """URDF sphere geometry."""
    return f'<sphere radius="{_num(radius)}"/>'


def _box_inertia(m: float, size: tuple[float, float, float]) -> tuple[float, float, float]:
    """Principal inertia of a solid box."""
    x, y, z = size
    return (m * (y * y + z * z) / 12, m * (x * x + z * z) / 12, m * (x * x + y * y) / 12)


def _cyl_inertia(m: float, r: float, h: float) -> tuple[float, float, float]:
    """Principal inertia of a solid cylinder along z."""
    i = m * (3 * r * r + h * h) / 12
    return (i, i, m * r * r / 2)


def _inertial(m: float, diag: tuple[float, float, float], origin: str | None = None) -> str:
    """URDF <inertial> with a diagonal inertia."""
    origin = origin or _xyz_rpy((0.0, 0.0, 0.0))
    ixx, iyy, izz = diag
    return (
        f'    <inertial>\n      {origin}\n      <mass value="{_num(m)}"/>\n'
        f'      <inertia ixx="{_num(ixx)}" ixy="0.0" ixz="0.0" iyy="{_num(iyy)}" iyz="0.0"'
        f' izz="{_num(izz)}"/>\n'
        "    </inertial>\n"
    )


_TINY = _inertial(1e-3, (1e-7, 1e-7, 1e-7))


def _shape(tag: str, origin: str, geom: str, material: str | None = None) -> str:
    """URDF <visual> or <collision> element."""
    mat = f'\n      <material name="{material}"/>' if material and tag == "visual" else ""
    return f"    <{tag}>\n      {origin}\n      <geometry>{geom}</geometry>{mat}\n    </{tag}>\n"


def _solid(origin: str, geom: str, material: str, collide: bool = True) -> str:
    """Visual (and collision) elements of one primitive."""
    out = _shape("visual", origin, geom, material)
    return out + (_shape("collision", origin, geom) if collide else "")


def _link(name: str, body: str = "") -> str:
    """URDF <link>."""
    return f'  <link name="{name}">\n{body}  </link>\n'


def _joint(name: str, kind: str, parent: str, child: str, origin: str, extra: str = "") -> str:
    """URDF <joint>."""
    return (
        f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
        f"    {origin}\n{extra}  </joint>\n"
    )


def _axis(xyz: tuple[float, float, float]) -> str:
    """URDF <axis>."""
    return f'    <axis xyz="{_vec(xyz)}"/>\n'


def _limit(lo: float | None, hi: float | None, effort: float, velocity: float) -> str:
    """URDF <limit> (no position bounds when lo or hi is None)."""
    bounds = "" if lo is None or hi is None else f'lower="{_num(lo)}" upper="{_num(hi)}" '
    return f'    <limit {bounds}effort="{_num(effort)}" velocity="{_num(velocity)}"/>\n'


_MATERIALS = {
    "body": "0.85 0.85 0.88 1",
    "dark": "0.15 0.15 0.17 1",
    "arm": "0.35 0.45 0.65 1",
    "sensor": "0.9 0.4 0.1 1",
}


def _materials() -> str:
    """Named URDF materials."""
    return "".join(
        f'  <material name="{n}">\n    <color rgba="{rgba}"/>\n  </material>\n'
        for n, rgba in _MATERIALS.items()
    )


def _base_part(p: RobotParams) -> str:
    """odom, the planar base joint and base_link with its body and mast."""
    body = (p.base_length, p.base_width, p.base_height)
    body_z = p.base_clearance + p.base_height / 2
    mast_h = p.mast_top - p.base_clearance - p.base_height
    mast = (p.mast_size, p.mast_size, mast_h)
    mast_z = p.base_clearance + p.base_height + mast_h / 2
    m = p.base_mass + p.mast_mass
    com_z = (p.base_mass * body_z + p.mast_mass * mast_z) / m
    com_x = p.mast_mass * p.mast_x / m
    inertia = _box_inertia(m, (p.base_length, p.base_width, p.mast_top))
    links = _link(ODOM_LINK)
    links += _joint(BASE_JOINT, "planar", ODOM_LINK, BASE_LINK, _xyz_rpy((0, 0, 0)), _axis((0, 0, 1)))
    links += _link(
        BASE_LINK,
        _inertial(m, inertia, _xyz_rpy((com_x, 0.0, com_z)))
        + _solid(_xyz_rpy((0.0, 0.0, body_z)), _box(body), "body")
        + _solid(_xyz_rpy((p.mast_x, 0.0, mast_z)), _box(mast), "dark"),
    )
    return links


def _wheel_part(p: RobotParams) -> str:
    """Two drive wheels (continuous) and two casters (fixed)."""
    out = ""
    wheel_geom = _cyl(p.wheel_radius, p.wheel_width)
    inertia = _cyl_inertia(p.wheel_mass, p.wheel_radius, p.wheel_width)
    for name, link, side in zip(WHEEL_JOINTS, WHEEL_LINKS, (1.0, -1.0), strict=True):
        rot = _xyz_rpy((0, 0, 0), (math.pi / 2, 0, 0))
        out += _link(link, _inertial(p.wheel_mass, inertia, rot) + _solid(rot, wheel_geom, "dark"))
        origin = _xyz_rpy((0.0, side * p.wheel_track / 2, p.wheel_radius))
        extra = _axis((0, 1, 0)) + _limit(None, None, 20.0, 20.0)
        out += _joint(name, "continuous", BASE_LINK, link, origin, extra)
    for link, sx in zip(CASTER_LINKS, (1.0, -1.0), strict=True):
        r = p.caster_radius
        shapes = _solid(_xyz_rpy((0, 0, 0)), _sphere(r), "dark")
        out += _link(link, _inertial(0.1, (4e-5, 4e-5, 4e-5)) + shapes)
        origin = _xyz_rpy((sx * p.caster_x, 0, r))
        out += _joint(link.replace("_link", "_joint"), "fixed", BASE_LINK, link, origin)
    return out


def _laser_part(p: RobotParams) -> str:
    """Two 2D lasers on diagonal corners of the base."""
    out = ""
    hx, hy = p.base_length / 2, p.base_width / 2
    mounts = ((LASER_FRONT_LINK, hx, hy, math.pi / 4), (LASER_REAR_LINK, -hx, -hy, -3 * math.pi / 4))
    for link, x, y, yaw in mounts:
        geom = _cyl(p.laser_radius, p.laser_length)
        out += _link(link, _TINY + _solid(_xyz_rpy((0, 0, 0)), geom, "sensor", collide=False))
        origin = _xyz_rpy((x, y, p.laser_height), (0, 0, yaw))
        out += _joint(link.replace("_link", "_joint"), "fixed", BASE_LINK, link, origin)
    return out


def _segment(start: np.ndarray, direction: np.ndarray, length: float, radius: float) -> str:
    """Visual and collision cylinder of a straight segment (direction in the x-z plane or along y-z)."""
    d = direction / np.linalg.norm(direction)
    roll = math.atan2(-d[1], d[2]) if abs(d[0]) < 1e-12 else 0.0
    pitch = math.pi / 2 if abs(d[0]) >= 1e-12 else 0.0
    center = start + d * length / 2
    return _solid(_xyz_rpy(tuple(center), (roll, pitch, 0.0)), _cyl(radius, length), "arm")


def _arm_link_geometry(p: RobotParams, i: int) -> tuple[str, str]:
    """Inertial and shape elements of arm link i (0-based): a joint housing plus links to the next joint."""
    r, m = p.arm_radius[i], p.arm_mass[i]
    shapes = _solid(_xyz_rpy((0, 0, 0)), _cyl(r, 2.4 * r), "arm")
    if i + 1 == len(p.dh):
        return _inertial(m, _cyl_inertia(m, r, 2.4 * r)), shapes
    nxt = p.dh[i + 1]
    offset = dh_joint_origin(nxt)[:3, 3]
    if nxt.a > 0:
        shapes += _segment(np.zeros(3), np.array([1.0, 0, 0]), nxt.a, 0.8 * r)
    if nxt.d > 0:
        shapes += _segment(np.array([nxt.a, 0, 0]), rot_x(nxt.alpha)[:3, 2], nxt.d, 0.8 * r)
    length = float(np.linalg.norm(offset)) + 2 * r
    diag = m * (length * length / 12 + r * r / 2)
    return _inertial(m, (diag, diag, diag), _xyz_rpy(tuple(offset / 2))), shapes


def _arm_part(p: RobotParams) -> str:
    """arm_base_link on the mast, the six DH joints and links."""
    d1 = p.dh[0].d
    pedestal = _solid(_xyz_rpy((0, 0, d1 / 2)), _cyl(p.arm_radius[0], d1), "arm") if d1 > 0 else ""
    out = _link(ARM_BASE_LINK, _TINY + pedestal)
    out += _joint("arm_mount_joint", "fixed", BASE_LINK, ARM_BASE_LINK, _origin(T_base_arm(p)))
    parent = ARM_BASE_LINK
    for i, (joint, link, row) in enumerate(zip(ARM_JOINTS, ARM_LINKS, p.dh, strict=True)):
        inertial, shapes = _arm_link_geometry(p, i)
        if i == len(p.dh) - 1:
            inertial, shapes = _last_link_body(p, shapes)
        out += _link(link, inertial + shapes)
        lim = _limit(p.arm_lower[i], p.arm_upper[i], p.arm_effort[i], p.arm_velocity[i])
        out += _joint(joint, "revolute", parent, link, _origin(dh_joint_origin(row)), _axis((0, 0, 1)) + lim)
        parent = link
    return out


def _last_link_body(p: RobotParams, wrist_shapes: str) -> tuple[str, str]:
    """Wrist, palm and camera housing of the last arm link."""
    palm = (*p.palm_size, p.palm_length)
    palm_origin = _xyz_rpy((0, 0, p.palm_length / 2))
    cam = T_link6_camera(p)
    cam_origin = _xyz_rpy((cam[0, 3], 0, cam[2, 3] - p.camera_size[0] / 2))
    cam_box = (p.camera_size[2], p.camera_size[1], p.camera_size[0])
    m = p.arm_mass[-1] + p.palm_mass
    inertial = _inertial(m, _box_inertia(m, (0.1, 0.12, 0.16)), _xyz_rpy((0, 0, p.palm_length / 2)))
    shapes = wrist_shapes + _solid(palm_origin, _box(palm), "dark")
    shapes += _solid(cam_origin, _box(cam_box), "sensor")
    return inertial, shapes


def _gripper_part(p: RobotParams) -> str:
    """Two independent prismatic fingers, the tool frame and the wrist camera frames."""
    last = ARM_LINKS[-1]
    out = ""
    fx, fy = p.finger_size
    size = (fx, fy, p.finger_length)
    for joint, link, side in zip(FINGER_JOINTS, FINGER_LINKS, (1.0, -1.0), strict=True):
        origin = _xyz_rpy((0, side * fy / 2, p.finger_length / 2))
        inertial = _inertial(p.finger_mass, _box_inertia(p.finger_mass, size), origin)
        out += _link(link, inertial + _solid(origin, _box(size), "dark"))
        lim = _limit(0.0, p.finger_max, p.finger_effort, p.finger_velocity)
        joint_origin = _xyz_rpy((0, 0, p.palm_length))
        out += _joint(joint, "prismatic", last, link, joint_origin, _axis((0, side, 0)) + lim)
    out += _link(EE_LINK, _TINY)
    out += _joint("ee_joint", "fixed", last, EE_LINK, _origin(T_tool(p)))
    out += _link(CAMERA_LINK, _TINY)
    out += _joint("camera_joint", "fixed", last, CAMERA_LINK, _origin(T_link6_camera(p)))
    out += _link(CAMERA_OPTICAL_FRAME, _TINY)
    optical = _origin(T_CAMERA_OPTICAL)
    out += _joint("camera_optical_joint", "fixed", CAMERA_LINK, CAMERA_OPTICAL_FRAME, optical)
    return out


def make_urdf(params: RobotParams | None = None) -> str:
    """URDF text of the whole robot."""
    p = params or RobotParams()
    body = _materials() + _base_part(p) + _wheel_part(p) + _laser_part(p) + _arm_part(p) + _gripper_part(p)
    return f'<?xml version="1.0"?>\n<robot name="kitchen_manipulator">\n{body}</robot>\n'


def urdf_path() -> Path:
    """Absolute path of the packaged robot.urdf."""
    return (Path(__file__).parent / "robot.urdf").resolve()


def main() -> None:
    """Print the URDF of the default robot."""
    print(make_urdf(RobotParams()), end="")


if __name__ == "__main__":
    main()
