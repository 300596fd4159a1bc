"""Tests of the arm primitives: IK, camera scan configurations and opening and closing doors in DART."""

from __future__ import annotations

import math
import re
from collections.abc import Callable

import numpy as np
import pytest

from iqa.evaluation.dataset import generate_dataset, home_scene
from services.manipulation.clearance import arm_obstacles, base_clear
from services.manipulation.door_approach import door_approach_pose
from services.manipulation.door_plans import DoorPlan, door_open_plan
from services.manipulation.handle_grasps import grasp_offset
from services.manipulation.ik import ArmIK, BasePose, look_rotation, rotation_angle
from services.manipulation.retreat import retreat_from
from services.manipulation.scan_poses import OVER_RAISES, SCAN_ANGLES, scan_configuration, scan_direction
from services.manipulation.sequence import DOOR_TOLERANCE, TRAJECTORY_TOLERANCE, Step, door_primitive, run_door
from services.manipulation.trajectory import MAX_JUMP, Trajectory
from services.manipulation.unreachable import Unreachable
from services.planner.layout import WIDE_OPENING, HomeLayout
from services.sim_bridge.core import JobResult, SimCore
from services.sim_bridge.settings import SimBridgeSettings
from world.arrangement import sample_arrangement
from world.robot import (
    ARM_HOME,
    ARM_JOINTS,
    ARM_TUCK,
    CAMERA_OPTICAL_FRAME,
    T_CAMERA_OPTICAL,
    RobotParams,
    T_base_arm,
    T_link6_camera,
    T_tool,
    T_world_base,
    dh_forward,
)
from world.scene import DEFAULT_SCENE, Scene, door_hinge, door_pose, load_scene

PARAMS = RobotParams()
TARGET = 0.9  # rad of door opening asked for (the approach pose leaves 0.1 rad to spare)
R_FORWARD = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # tool along +x, camera upright


@pytest.fixture
def core(settings: SimBridgeSettings, scene: Scene) -> SimCore:
    """A fresh core: robot at the dock, doors closed, time 0."""
    return SimCore(settings, scene, sample_arrangement(scene, 0))


@pytest.fixture(scope="module")
def approach(scene: Scene) -> dict[str, BasePose | str]:
    """Approach pose of each container's door (or the Unreachable message), found once."""
    out: dict[str, BasePose | str] = {}
    for c in scene.containers:
        try:
            out[c.name] = door_approach_pose(door_hinge(c), min(TARGET, c.door.max_angle), scene=scene)
        except Unreachable as e:
            out[c.name] = str(e)
    return out


@pytest.fixture(scope="module")
def ik() -> ArmIK:
    """An IK model of the packaged robot."""
    return ArmIK()


def camera_in_arm(q: np.ndarray) -> np.ndarray:
    """Optical camera frame in arm_base_link from the DH table."""
    return dh_forward(q, PARAMS) @ np.linalg.inv(T_tool(PARAMS)) @ T_link6_camera(PARAMS) @ T_CAMERA_OPTICAL


# ---------------------------------------------------------------------------------------------- IK


def test_ik_reaches_targets_and_respects_limits(ik: ArmIK) -> None:
    base = (1.0, 2.0, 0.7)
    T_base = T_world_base(*base)
    lower, upper = np.array(PARAMS.arm_lower), np.array(PARAMS.arm_upper)
    for x, y, z in [(0.6, 0.0, 0.3), (0.7, 0.2, 0.9), (0.65, -0.1, 1.5)]:
        target = T_base @ np.eye(4)
        target[:3, :3] = T_base[:3, :3] @ R_FORWARD
        target[:3, 3] = (T_base @ np.array([x, y, z, 1.0]))[:3]
        res = ik.solve(target, base)
        assert res.success, (x, y, z, res)
        assert res.position_error < 1e-3 and res.orientation_error < 1e-2
        assert np.all(res.q >= lower - 1e-9) and np.all(res.q <= upper + 1e-9)
        T_dh = T_base @ T_base_arm(PARAMS) @ dh_forward(res.q, PARAMS)
        assert np.linalg.norm(T_dh[:3, 3] - target[:3, 3]) < 1e-3
        assert rotation_angle(T_dh[:3, :3], target[:3, :3]) < 1e-2


def test_ik_reports_unreachable_targets(ik: ArmIK) -> None:
    base = (1.0, 2.0, 0.0)
    far = np.eye(4)
    far[:3, :3] = R_FORWARD
    far[:3, 3] = (3.0, 2.0, 1.0)  # 2 m ahead
    res = ik.solve(far, base)
    assert not res.success
    assert res.position_error > 0.5
    behind_floor = far.copy()
    behind_floor[:3, 3] = (0.2, 2.0, -0.5)  # under the floor, behind the base
    assert not ik.solve(behind_floor, base).success


def test_camera_pose_ik_aims_the_camera(ik: ArmIK) -> None:
    base = (0.5, 0.5, -0.4)
    position = (T_world_base(*base) @ np.array([0.75, 0.1, 1.0, 1.0]))[:3]
    direction = np.array([0.3, -0.8, -0.5])
    res = ik.camera_pose_ik(position, direction, base)
    assert res.success, res
    T = ik.forward(res.q, base, CAMERA_OPTICAL_FRAME)
    np.testing.assert_allclose(T[:3, 3], position, atol=1e-3)
    np.testing.assert_allclose(T[:3, 2], direction / np.linalg.norm(direction), atol=1e-2)
    assert abs(T[2, 0]) < 1e-2  # image x stays horizontal: upright
    np.testing.assert_allclose(look_rotation(np.array([1.0, 0, 0]))[:, 0], [0, -1, 0], atol=1e-12)


# ---------------------------------------------------------------------------------------------- scanning


@pytest.mark.parametrize("direction", list(SCAN_ANGLES))
def test_scan_configuration_camera_directions(direction: str) -> None:
    q = scan_configuration(direction)  # type: ignore[arg-type]
    assert q.shape == (6,)
    T = camera_in_arm(q)
    axis = T[:3, 2]
    np.testing.assert_allclose(axis, scan_direction(direction), atol=1e-2)  # type: ignore[arg-type]
    yaw, pitch = math.atan2(axis[1], axis[0]), math.asin(np.clip(axis[2], -1, 1))
    expected = {"forward": (0, 0), "up": (0, 35), "down": (0, -45), "left": (60, 0), "right": (-60, 0),
                "over": (0, -30)}[direction]
    assert math.degrees(yaw) == pytest.approx(expected[0], abs=1.0)
    assert math.degrees(pitch) == pytest.approx(expected[1], abs=1.0)
    assert abs(T[2, 0]) < 1e-2  # upright image
    assert float(np.max(np.abs(q - np.array(ARM_TUCK)))) < math.pi  # a short move from the tucked rest
    tucked = camera_in_arm(np.array(ARM_TUCK))[:3, 3]
    if direction == "over":  # raised straight over its tucked place, no further out
        assert float(np.linalg.norm(T[:2, 3] - tucked[:2])) < 0.01
        assert T[2, 3] - tucked[2] >= min(OVER_RAISES) - 0.01
    else:
        assert float(np.linalg.norm(T[:3, 3] - tucked)) < 0.1  # the camera stays near its tucked place
    if direction == "forward":
        np.testing.assert_allclose(q, ARM_TUCK)


def test_scan_configuration_rejects_unknown() -> None:
    with pytest.raises(ValueError, match="unknown scan direction"):
        scan_configuration("behind")  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------- doors in DART


def run_job(core: SimCore, start: Callable[[Callable[[JobResult], None]], None], max_seconds: float) -> JobResult:
    """Start a core command and step until it reports."""
    results: list[JobResult] = []
    start(results.append)
    for _ in range(round(max_seconds / core.dt)):
        core.step()
        if results:
            return results[0]
    raise AssertionError(f"no result after {max_seconds} s of sim time")


def follow(core: SimCore, traj: Trajectory) -> None:
    """Execute one arm trajectory to its end."""
    res = run_job(core, lambda done: core.follow_trajectory(traj.names, traj.times, traj.positions, 0.01, done),
                  traj.duration + 5.0)
    assert res.success, res.message


def grip(core: SimCore, opening: float) -> None:
    """Move the fingers to an opening."""
    run_job(core, lambda done: core.move_gripper(opening, done), 5.0)


def execute(core: SimCore, plan: DoorPlan) -> float:
    """Run a door plan through the core; returns the door angle at the release."""
    grip(core, plan.open_opening)
    follow(core, plan.pre_grasp)
    follow(core, plan.grasp)
    grip(core, plan.grasp_opening)
    held = core.grasp_door(plan.container)
    assert held.success, held.message
    follow(core, plan.arc)
    released = core.release_door()
    assert released.success, released.message
    grip(core, plan.open_opening)
    follow(core, plan.retreat)
    return float(released.values["door_angle"])


def check_plan(plan: DoorPlan, q_start: np.ndarray) -> None:
    """Trajectories name the arm joints, run forward in time and never jump."""
    prev = q_start
    for _, traj in plan.trajectories():
        assert traj.names == list(ARM_JOINTS)
        assert traj.positions.shape == (len(traj.times), 6)
        assert np.all(np.diff(traj.times) > 0) and traj.times[0] > 0
        steps = np.abs(np.diff(np.vstack([prev, traj.positions]), axis=0))
        assert float(steps.max()) <= MAX_JUMP + 1e-9
        prev = traj.end
    np.testing.assert_allclose(plan.retreat.end, ARM_TUCK, atol=1e-9)  # tucked for driving


@pytest.mark.slow
@pytest.mark.parametrize("container", ["fridge", "microwave", "cabinet_0"])
def test_open_and_close_door(core: SimCore, scene: Scene, approach: dict[str, BasePose | str],
                             container: str) -> None:
    sim = core.sim
    assert set(approach) == set(sim.hinges)
    hinge = sim.hinges[container]
    target = min(TARGET, hinge.max_angle)
    pose = approach[container]
    if isinstance(pose, str):  # reported, not faked: which door, how far it would get and why not further
        assert container not in ("fridge", "microwave"), pose
        assert pose.startswith(f"{container}: no base pose in free space opens the door to {target:.2f} rad")
        assert re.search(rf"best: {container}: door reaches only [0-9.]+ rad of [0-9.]+ rad from base pose", pose), pose
        return
    assert base_clear(pose, hinge, target, scene)
    sim.robot.set_base_pose(*pose)
    q0 = sim.robot.arm_positions()
    plan = door_open_plan(hinge, pose, q0, target, scene=scene)
    check_plan(plan, q0)
    assert plan.arc_angles[0] == 0.0 and plan.arc_angles[-1] == pytest.approx(target)

    released = execute(core, plan)
    assert released >= 0.8 * target
    after = sim.door_angles()[container]
    assert after == pytest.approx(released, abs=0.05)  # it stays open after the release and the retreat
    np.testing.assert_allclose(sim.robot.arm_positions(), ARM_TUCK, atol=0.01)
    assert sim.robot.base_pose() == pytest.approx(pose, abs=1e-3)
    assert all(a < 1e-3 for n, a in sim.door_angles().items() if n != container)

    q1 = sim.robot.arm_positions()
    closing = door_open_plan(hinge, pose, q1, target, close=True, current_angle=after, scene=scene,
                             grasp=plan.T_handle_tool)
    check_plan(closing, q1)
    assert closing.arc_angles[0] == pytest.approx(after) and closing.arc_angles[-1] == 0.0
    execute(core, closing)
    assert sim.door_angles()[container] < 0.1


@pytest.mark.slow
def test_unreachable_door_is_reported(scene: Scene, approach: dict[str, BasePose | str]) -> None:
    hinge = door_hinge(scene.container("fridge"))
    far = (1.0, 3.0, 0.0)  # across the room
    with pytest.raises(Unreachable, match=r"fridge: the handle at 0\.00 rad is out of reach from base pose"):
        door_open_plan(hinge, far, np.array(ARM_HOME), TARGET)
    pose = approach["fridge"]
    assert not isinstance(pose, str)
    with pytest.raises(Unreachable, match=r"fridge: door reaches only [0-9.]+ rad of 1\.90 rad from base pose"):
        door_open_plan(hinge, pose, np.array(ARM_HOME), 1.9, scene=scene)


class CoreDriver:
    """The manipulation sequences' driver on a bare core (as the bridge serves it)."""

    def __init__(self, core: SimCore) -> None:
        self.core = core

    @staticmethod
    def _step(r: JobResult) -> Step:
        return Step(r.success, r.message, r.end_time, r.values.get("door_angle"))

    def trajectory(self, traj: Trajectory) -> Step:
        return self._step(run_job(self.core, lambda done: self.core.follow_trajectory(
            traj.names, traj.times, traj.positions, TRAJECTORY_TOLERANCE, done), traj.duration + 10.0))

    def gripper(self, opening: float) -> Step:
        return self._step(run_job(self.core, lambda done: self.core.move_gripper(opening, done), 5.0))

    def grasp(self, container: str) -> Step:
        return self._step(self.core.grasp_door(container))

    def release(self) -> Step:
        return self._step(self.core.release_door())

    def arm_positions(self) -> np.ndarray:
        return self.core.sim.robot.arm_positions()


@pytest.mark.slow
def test_a_door_held_a_little_off_the_plan_is_judged_by_its_angle(core: SimCore,
                                                                   approach: dict[str, BasePose | str]) -> None:
    """Odometry a few cm off: the hand closes off the planned grasp and the held arm cannot follow its
    setpoints exactly, yet the door reaches its angle; the primitive says so and reports the angle."""
    sim = core.sim
    true_pose = approach["microwave"]
    assert not isinstance(true_pose, str)
    sim.robot.set_base_pose(*true_pose)
    believed = (true_pose[0] + 0.02, true_pose[1] - 0.015, true_pose[2] + 0.02)
    hinge = sim.hinges["microwave"]
    plan = door_open_plan(hinge, believed, sim.robot.arm_positions(), TARGET, scene=core.sim.scene)
    result = run_door(CoreDriver(core), plan, lambda q, a: retreat_from(hinge, believed, q, a, core.sim.scene))
    assert result.success, result.message
    assert abs(result.door_angle - TARGET) <= DOOR_TOLERANCE
    # the retreat starts from the measured arm, so the fingers leave the handle without dragging the door
    assert sim.door_angles()["microwave"] == pytest.approx(result.door_angle, abs=0.03)


@pytest.mark.slow
def test_a_door_open_narrow_is_regrasped_from_a_second_pose_and_opened_wider(settings: SimBridgeSettings) -> None:
    """A test home's fridge opens to 0.9 rad from where the closed handle is in reach (its leaf then stands
    across the opening); from a second base pose the robot grasps the handle where the door stands and opens
    it past WIDE_OPENING, in DART."""
    scene = home_scene(generate_dataset(0).home("home_027"))
    core = SimCore(settings, scene, sample_arrangement(scene, 0))
    layout = HomeLayout(scene)
    first, second = layout.approach_pose("fridge"), layout.widen_pose("fridge")
    assert first is not None and second is not None
    limit = layout.first_opening("fridge")  # the angle the re-grasp was planned from
    assert 0.5 < limit < WIDE_OPENING
    sim, doors = core.sim, {}
    sim.robot.set_base_pose(*first)
    opened = door_primitive(CoreDriver(core), scene, "fridge", False, first, sim.robot.arm_positions(), doors, 0.0,
                            max_angle=limit)
    narrow = sim.door_angles()["fridge"]
    assert 0.5 < narrow <= limit + DOOR_TOLERANCE, opened.message
    assert doors["fridge"].angle == pytest.approx(narrow, abs=0.03)
    sim.robot.set_base_pose(*second)
    wider = door_primitive(CoreDriver(core), scene, "fridge", False, second, sim.robot.arm_positions(), doors,
                           opened.end_time)
    assert sim.door_angles()["fridge"] >= WIDE_OPENING, wider.message
    np.testing.assert_allclose(sim.robot.arm_positions(), ARM_TUCK, atol=0.05)  # tucked to drive on


@pytest.mark.slow
def test_an_opening_goes_no_wider_than_asked(core: SimCore, approach: dict[str, BasePose | str]) -> None:
    """The microwave, which opens to 1.5 rad from its approach pose, stops at the widest planned angle within
    the one asked; an angle below every planned one is refused with the reason and leaves the door shut."""
    pose = approach["microwave"]
    assert not isinstance(pose, str)
    sim, doors = core.sim, {}
    sim.robot.set_base_pose(*pose)
    refused = door_primitive(CoreDriver(core), core.sim.scene, "microwave", False, pose, sim.robot.arm_positions(),
                             doors, 0.0, max_angle=0.3)
    assert not refused.success and "at most the 0.30 rad asked" in refused.message
    assert sim.door_angles()["microwave"] < 0.02 and "microwave" not in doors
    opened = door_primitive(CoreDriver(core), core.sim.scene, "microwave", False, pose, sim.robot.arm_positions(),
                            doors, 0.0, max_angle=1.0)
    assert opened.success, opened.message
    assert 0.9 - DOOR_TOLERANCE <= sim.door_angles()["microwave"] <= 1.0 + DOOR_TOLERANCE


@pytest.mark.slow
def test_both_leaves_of_a_double_door_open_in_dart(settings: SimBridgeSettings) -> None:
    """Two flush cabinets whose free edges meet (a double door; its handles 10 cm apart): each leaf opens
    wide from its approach pose without the hand catching the other leaf's handle, and closes again."""
    scene = home_scene(generate_dataset(0, train_homes=1, test_homes=2, tasks_per_home=4).home("home_001"))
    core = SimCore(settings, scene, sample_arrangement(scene, 0))
    layout, sim, doors, t = HomeLayout(scene), core.sim, {}, 0.0
    for name in ("cabinet_0", "cabinet_1"):
        other = door_hinge(scene.container("cabinet_1" if name == "cabinet_0" else "cabinet_0"))
        handle = door_pose(other, 0.0)[1]
        pose = layout.approach_pose(name)
        assert pose is not None
        obstacles = arm_obstacles(scene, door_hinge(scene.container(name)), pose)
        assert any(np.allclose(T, handle) for T, _ in obstacles)  # the neighbour's handle is one
        sim.robot.set_base_pose(*pose)
        opened = door_primitive(CoreDriver(core), scene, name, False, pose, sim.robot.arm_positions(), doors, t)
        assert opened.success and sim.door_angles()[name] >= 1.0, opened.message
        closed = door_primitive(CoreDriver(core), scene, name, True, pose, sim.robot.arm_positions(), doors,
                                opened.end_time)
        assert sim.door_angles()[name] < 0.1, closed.message
        t = closed.end_time


@pytest.mark.slow
def test_an_opening_may_stop_short_where_the_arm_still_holds_the_door(scene: Scene,
                                                                      approach: dict[str, BasePose | str]) -> None:
    pose = approach["fridge"]
    assert not isinstance(pose, str)
    hinge = door_hinge(scene.container("fridge"))
    with pytest.raises(Unreachable):
        door_open_plan(hinge, pose, np.array(ARM_TUCK), 1.9, current_angle=0.3, scene=scene)
    plan = door_open_plan(hinge, pose, np.array(ARM_TUCK), 1.9, current_angle=0.3, scene=scene, at_least=0.5)
    assert 0.5 <= plan.target_angle < 1.9 and plan.arc_angles[-1] == pytest.approx(plan.target_angle)
    check_plan(plan, np.array(ARM_TUCK))


class ScriptedDriver:
    """A driver that fails the named trajectories and the grasp on request, and records what it was sent."""

    def __init__(self, plan: DoorPlan, fail_reach: bool, grasp_ok: bool) -> None:
        self.plan, self.fail_reach, self.grasp_ok = plan, fail_reach, grasp_ok
        self.sent: list[Trajectory] = []

    def trajectory(self, traj: Trajectory) -> Step:
        self.sent.append(traj)
        blocked = self.fail_reach and traj is self.plan.grasp
        return Step(not blocked, "goal not reached: max joint error 0.27 rad" if blocked else "done", 1.0)

    def gripper(self, opening: float) -> Step:
        return Step(True, "opening reached", 1.0)

    def grasp(self, container: str) -> Step:
        return Step(self.grasp_ok, "held" if self.grasp_ok else "tool is 0.09 m from it", 1.0, 0.0)

    def release(self) -> Step:
        return Step(True, "released", 1.0, 0.9)

    def arm_positions(self) -> np.ndarray:
        return self.plan.arc.end


@pytest.mark.slow
@pytest.mark.parametrize("grasp_ok", [True, False])
def test_a_reach_stopped_by_the_handle_lets_the_grasp_decide(scene: Scene, approach: dict[str, BasePose | str],
                                                             grasp_ok: bool) -> None:
    pose = approach["microwave"]
    assert not isinstance(pose, str)
    plan = door_open_plan(door_hinge(scene.container("microwave")), pose, np.array(ARM_HOME), TARGET, scene=scene)
    driver = ScriptedDriver(plan, fail_reach=True, grasp_ok=grasp_ok)
    result = run_door(driver, plan)
    assert result.success is grasp_ok
    if grasp_ok:
        assert driver.sent[2] is plan.arc  # held: the door was moved as planned
    else:  # not held: the arm backs out the way it came, home and tucked, and the message says why
        assert "grasp the handle failed" in result.message and "after reach the handle" in result.message
        back = driver.sent[-1]
        np.testing.assert_allclose(back.end, ARM_TUCK)
        assert float(np.max(np.abs(np.diff(back.positions, axis=0)))) <= MAX_JUMP + 1e-9


@pytest.mark.parametrize("tilt, pitch", [(0.0, 0.0), (0.4, 0.0), (0.0, -0.7), (-0.4, -0.7)])
def test_grasps_are_frames_tipped_as_asked(tilt: float, pitch: float) -> None:
    hinge = door_hinge(load_scene(DEFAULT_SCENE).container("fridge"))
    T_handle = door_pose(hinge, 0.0)[1]
    T = T_handle @ grasp_offset(hinge, tilt, pitch)
    R = T[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(T[:3, 3], T_handle[:3, 3])  # the tool sits on the handle
    z = R[:, 2]
    assert math.asin(-z[2]) == pytest.approx(pitch)  # tipped down by pitch (negative: from below)
    into = -T_handle[:3, 1]  # the door's inward normal
    assert math.atan2(np.cross(into, z)[2], float(np.dot(into[:2], z[:2]))) == pytest.approx(tilt)
    assert abs(R[2, 1]) < 1e-9  # fingers close level, across the upright bar
