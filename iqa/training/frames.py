"""Training frames for the detector, rendered from the simulator's homes with varied appearance.

For each home, arrangements are drawn (from the home's habits or uniformly), doors are set to random
angles, and the wrist camera is placed where the robot would look from: near the planner's viewpoints
of receptacles (with base and arm jitter), at random free poses, and close to an object as a closer look
with the arm brings it (0.3–0.6 m, pitched down onto it, from the side a free base pose faces). Each frame
gets its own lighting direction, per-solid color jitter, a low-frequency texture field, sensor noise, gain and gamma, so
that color alone does not give the class away; a share of the training frames (`sim_share`) may keep
the simulator's own appearance, the one the robot's camera has. Labels are the camera's instance labels.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from services.manipulation.ik import ArmIK
from services.manipulation.scan_poses import SCAN_ANGLES, scan_configuration
from services.planner.layout import HomeLayout, Viewpoint
from services.sim_bridge.raycast import BatchRaycaster
from services.sim_bridge.sensors import render_rgbd
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import arrangement_solids, sample_arrangement
from world.geometry import Solid
from world.habits import uniform_habits
from world.robot import CAMERA_OPTICAL_FRAME
from world.scene import Scene, scene_solids
from world.sensors import CameraFrame, CameraSpec

MIN_VALID_SHARE = 0.5  # frames with less valid depth than this (camera against a wall) are drawn again
CLOSE_PITCHES = (math.radians(30.0), math.radians(75.0))  # a close view's axis below the horizontal
CLOSE_AIM_JITTER = 0.04  # m, the point a close view aims at around its object (objects are not always centered)
CLOSE_ROLL_JITTER = 0.2  # rad about the optical axis


@dataclass(frozen=True)
class FrameSettings:
    """How frames are drawn for one home."""

    frames: int = 400
    frames_per_arrangement: int = 20
    uniform_share: float = 0.3  # arrangements that ignore the home's habits
    open_door_share: float = 0.5  # chance that a door is open in an arrangement
    object_view_share: float = 0.75  # frames aimed at an object of the arrangement
    free_view_share: float = 0.1  # frames from random free poses (the rest: near receptacle viewpoints)
    close_view_share: float = 0.25  # frames close to an object in view (an open container's or on a surface)
    close_min_distance: float = 0.3  # m from the camera to the object of a close view
    close_max_distance: float = 0.6  # m
    base_jitter: float = 0.25  # m, around a viewpoint
    yaw_jitter: float = 0.35  # rad
    joint_jitter: float = 0.04  # rad per arm joint
    color_jitter: float = 0.12  # relative, per solid and channel
    texture: float = 0.12  # relative amplitude of the low-frequency texture field
    noise: float = 6.0  # max std of per-pixel sensor noise (0..255)
    depth_noise: float = 0.005  # m, std of depth noise
    varied: bool = True  # False: the simulator's own rendering (its light, no jitter, texture or noise)
    sim_share: float = 0.0  # of varied frames, the share rendered as the simulator renders them (the robot's view)


@dataclass(frozen=True)
class RenderedFrame:
    """One training frame."""

    color: np.ndarray  # (H,W,3) uint8
    depth: np.ndarray  # (H,W) float32 metres, NaN where invalid
    labels: np.ndarray  # (H,W) uint16 class * LABEL_STRIDE + instance


def _door_angles(rng: np.random.Generator, scene: Scene, share: float, holding: set[str]) -> dict[str, float]:
    """Random door angles: a door open with probability `share` (higher if it holds objects), random angle."""
    out = {}
    for c in scene.containers:
        p = (1 + share) / 2 if c.name in holding else share
        if c.door is not None and rng.random() < p:
            out[c.name] = float(rng.uniform(0.25, c.door.max_angle))
    return out


def jitter_colors(rng: np.random.Generator, solids: list[Solid], amount: float) -> list[Solid]:
    """Solids with their colors scaled per channel and overall (geometry and labels unchanged)."""
    out = []
    for s in solids:
        gain = rng.uniform(1 - amount, 1 + amount) * rng.uniform(1 - amount / 2, 1 + amount / 2, 3)
        color = tuple(float(v) for v in np.clip(np.asarray(s.color) * gain, 0.0, 1.0))
        out.append(Solid(s.name, s.kind, s.size, s.pose, color, s.label))
    return out


def light_direction(rng: np.random.Generator) -> tuple[float, float, float]:
    """A random light direction from above (elevation 30..85 degrees)."""
    az, el = rng.uniform(-math.pi, math.pi), rng.uniform(math.radians(30), math.radians(85))
    return math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), -math.sin(el)


def degrade(rng: np.random.Generator, frame: CameraFrame, s: FrameSettings) -> RenderedFrame:
    """Texture field, gain, gamma and sensor noise on the color; noise on the depth."""
    h, w = frame.depth.shape
    coarse = rng.normal(0.0, 1.0, (h // 12 + 2, w // 12 + 2, 1))
    field = ndimage.zoom(coarse, (h / coarse.shape[0], w / coarse.shape[1], 1), order=1)[:h, :w]
    color = frame.color.astype(np.float32) / 255.0
    color *= 1.0 + s.texture * np.clip(field, -2.0, 2.0).astype(np.float32)
    color = np.clip(color * rng.uniform(0.75, 1.25), 0.0, 1.0) ** rng.uniform(0.8, 1.25)
    color = color * 255.0 + rng.normal(0.0, rng.uniform(0.0, s.noise), color.shape)
    depth = frame.depth + rng.normal(0.0, s.depth_noise, frame.depth.shape).astype(np.float32)
    return RenderedFrame(np.clip(color + 0.5, 0, 255).astype(np.uint8), depth.astype(np.float32),
                         frame.labels.astype(np.uint16))


def camera_spec() -> CameraSpec:
    """The simulated camera as the bridge's settings define it."""
    return SimBridgeSettings().camera.spec()


class CameraSampler:
    """Camera poses where the robot would look from, in one home."""

    def __init__(self, scene: Scene, settings: FrameSettings, ik: ArmIK | None = None) -> None:
        self.scene, self.settings = scene, settings
        self.layout = HomeLayout(scene)
        self.views: dict[str, Viewpoint] = dict(self.layout.viewpoints)
        self.ik = ik or ArmIK()
        free = np.argwhere(self.layout.free)
        spec = self.layout.spec
        self.free_xy = np.column_stack([spec.origin_x + (free[:, 1] + 0.5) * spec.resolution,
                                        spec.origin_y + (free[:, 0] + 0.5) * spec.resolution])
        self.camera_height = {d: float(self.ik.forward(scan_configuration(d), (0.0, 0.0, 0.0),
                                                       CAMERA_OPTICAL_FRAME)[2, 3]) for d in SCAN_ANGLES}

    def _near(self, rng: np.random.Generator, x: float, y: float, radius: float) -> tuple[float, float]:
        """A free point within `radius` of (x, y), or (x, y) if none was drawn."""
        for _ in range(20):
            dx, dy = rng.uniform(-radius, radius, 2)
            if self.layout.is_free(x + dx, y + dy):
                return float(x + dx), float(y + dy)
        return x, y

    def _toward(self, rng: np.random.Generator, target: np.ndarray) -> tuple[tuple[float, float, float], str]:
        """A base pose facing a target point from its receptacle's viewpoint or a free point nearby."""
        for _ in range(30):
            x, y = self.free_xy[rng.integers(len(self.free_xy))]
            if 0.5 <= math.hypot(target[0] - x, target[1] - y) <= 1.8:
                break
        yaw = math.atan2(target[1] - y, target[0] - x) + rng.normal(0.0, 0.2)
        dist = math.hypot(target[0] - x, target[1] - y)
        pitch = {d: math.atan2(target[2] - h, dist) for d, h in self.camera_height.items()}
        scan = min(("forward", "up", "down", "over"), key=lambda d: abs(pitch[d] - SCAN_ANGLES[d][1]))
        return (float(x), float(y), float(yaw)), scan

    def _base_pose(self, rng: np.random.Generator, targets: list[tuple[str, np.ndarray]]
                   ) -> tuple[tuple[float, float, float], str]:
        """A base pose and a scan direction: at an object, near a viewpoint or anywhere free."""
        s = self.settings
        mode = rng.random()
        if targets and mode < s.object_view_share:
            receptacle, target = targets[rng.integers(len(targets))]
            view = self.views.get(receptacle)
            if view is not None and rng.random() < 0.5:
                x, y = self._near(rng, view.pose[0], view.pose[1], s.base_jitter)
                yaw = math.atan2(target[1] - y, target[0] - x) + rng.normal(0.0, 0.2)
                return (x, y, float(yaw)), view.scan
            return self._toward(rng, target)
        if mode < s.object_view_share + s.free_view_share or not self.views:
            x, y = self.free_xy[rng.integers(len(self.free_xy))]
            return (float(x), float(y), float(rng.uniform(-math.pi, math.pi))), str(rng.choice(list(SCAN_ANGLES)))
        view = list(self.views.values())[rng.integers(len(self.views))]
        x, y = self._near(rng, view.pose[0], view.pose[1], s.base_jitter)
        yaw = view.pose[2] + rng.uniform(-s.yaw_jitter, s.yaw_jitter)
        return (x, y, float(yaw)), view.scan

    def close_pose(self, rng: np.random.Generator, target: np.ndarray) -> tuple[np.ndarray, float]:
        """T_world_optical of a close view of a target point and the distance to it: the camera on the side
        of a free point 0.4–1.1 m away, pitched down onto the point, with a little roll."""
        s = self.settings
        for _ in range(30):
            x, y = self.free_xy[rng.integers(len(self.free_xy))]
            if 0.4 <= math.hypot(target[0] - x, target[1] - y) <= 1.1:
                break
        heading = math.atan2(target[1] - y, target[0] - x) + rng.normal(0.0, 0.15)
        pitch = rng.uniform(*CLOSE_PITCHES)
        axis = np.array([math.cos(pitch) * math.cos(heading), math.cos(pitch) * math.sin(heading), -math.sin(pitch)])
        distance = float(rng.uniform(s.close_min_distance, s.close_max_distance))
        aim = target + rng.uniform(-CLOSE_AIM_JITTER, CLOSE_AIM_JITTER, 3)
        return look_at(aim - distance * axis, axis, float(rng.normal(0.0, CLOSE_ROLL_JITTER))), distance

    def camera_pose(self, rng: np.random.Generator, targets: list[tuple[str, np.ndarray]]) -> np.ndarray:
        """T_world_optical of a sampled base pose and a jittered scan configuration."""
        base, scan = self._base_pose(rng, targets)
        q = scan_configuration(scan) + rng.uniform(-1, 1, 6) * self.settings.joint_jitter
        return self.ik.forward(q, base, CAMERA_OPTICAL_FRAME)


def look_at(position: np.ndarray, axis: np.ndarray, roll: float = 0.0) -> np.ndarray:
    """T_world_optical of a camera at `position` whose optical axis (z) is `axis`, x to the right and y down
    (the horizon level), turned by `roll` about the axis; the axis must not be vertical."""
    z = axis / np.linalg.norm(axis)
    x = np.cross(z, (0.0, 0.0, 1.0))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    c, s = math.cos(roll), math.sin(roll)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = c * x + s * y, -s * x + c * y, z, position
    return T


def _in_view(depth: np.ndarray, distance: float) -> bool:
    """Whether a close view sees its object: the depth at the middle of the frame is neither missing nor much
    nearer than the object (the camera inside furniture, or something between)."""
    h, w = depth.shape
    middle = depth[h // 2 - h // 8:h // 2 + h // 8, w // 2 - w // 8:w // 2 + w // 8]
    finite = middle[np.isfinite(middle)]
    return finite.size > middle.size // 2 and float(np.median(finite)) >= 0.6 * distance


def render_home(scene: Scene, seed: int, settings: FrameSettings = FrameSettings(),
                spec: CameraSpec | None = None) -> Iterator[RenderedFrame]:
    """`settings.frames` frames of one home seen by the camera `spec` (the bridge's), deterministic in `seed`."""
    spec = spec or camera_spec()
    rng = np.random.default_rng(seed)
    sampler = CameraSampler(scene, settings)
    uniform = uniform_habits(scene)
    made = 0
    while made < settings.frames:
        habits = uniform if rng.random() < settings.uniform_share else None
        arrangement = sample_arrangement(scene, int(rng.integers(2**31)), habits=habits)
        containers = {r.name: r.container for r in scene.receptacles}
        holding = {containers[o.receptacle] for o in arrangement.objects if containers.get(o.receptacle)}
        doors = _door_angles(rng, scene, settings.open_door_share, holding)
        solids = scene_solids(scene, doors)
        solids += arrangement_solids(arrangement)
        caster = BatchRaycaster(solids)
        targets = [(o.receptacle, np.array([o.x, o.y, o.z + 0.03])) for o in arrangement.objects]
        shut = {c.name for c in scene.containers if c.door is not None and c.name not in doors}
        in_sight = [t for r, t in targets if containers.get(r) not in shut]
        for _ in range(min(settings.frames_per_arrangement, settings.frames - made)):
            varied = settings.varied and not (settings.sim_share > 0.0 and rng.random() < settings.sim_share)
            close = settings.close_view_share > 0.0 and bool(in_sight) and rng.random() < settings.close_view_share
            for _attempt in range(10):
                if close:
                    T, distance = sampler.close_pose(rng, in_sight[rng.integers(len(in_sight))])
                else:
                    T = sampler.camera_pose(rng, targets)
                if varied:
                    frame = render_rgbd(caster, jitter_colors(rng, solids, settings.color_jitter), T, spec,
                                        light_direction(rng))
                else:
                    frame = render_rgbd(caster, None, T, spec)
                if np.isfinite(frame.depth).mean() >= MIN_VALID_SHARE and (not close or _in_view(frame.depth,
                                                                                              distance)):
                    break
            yield degrade(rng, frame, settings) if varied else RenderedFrame(frame.color, frame.depth,
                                                                                      frame.labels.astype(np.uint16))
            made += 1
