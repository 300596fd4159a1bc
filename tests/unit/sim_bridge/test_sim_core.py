"""Tests of the simulation core on the default scene: base, arm, gripper, doors, grasps and sensors."""

from __future__ import annotations

import math
from collections.abc import Callable

import dartpy as dart
import numpy as np
import pytest

from services.mapping.odometry import se2_matrix
from services.sim_bridge.core import JobResult, Readings, SimCore
from services.sim_bridge.raycast import BatchRaycaster
from services.sim_bridge.settings import SimBridgeSettings
from support.placo_ik import solve_arm
from world.arrangement import Arrangement, sample_arrangement
from world.robot import (
    ARM_HOME,
    ARM_JOINTS,
    ARM_TUCK,
    EE_LINK,
    FINGER_JOINTS,
    ROBOT_RADIUS,
    WHEEL_JOINTS,
)
from world.scene import Scene, box_corners_xy, door_pose

# tool looking along world +x with the camera upright (tool x down, y left)
R_FORWARD = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
REACH = 0.6  # m from the base center to the tool when grasping a handle straight ahead


@pytest.fixture(scope="module")
def arrangement(scene: Scene) -> Arrangement:
    """A sampled arrangement of objects in the default scene."""
    return sample_arrangement(scene, 0)


@pytest.fixture
def core(settings: SimBridgeSettings, scene: Scene, arrangement: Arrangement) -> SimCore:
    """A fresh core: robot at the dock, doors closed, time 0."""
    return SimCore(settings, scene, arrangement)


def run(core: SimCore, seconds: float, before: Callable[[], None] | None = None) -> list[Readings]:
    """Step the core for some sim time, calling `before` ahead of every step; returns the readings."""
    out = []
    for _ in range(round(seconds / core.dt)):
        if before is not None:
            before()
        out.append(core.step())
    return out


def run_until_done(core: SimCore, results: list[JobResult], max_seconds: float) -> None:
    """Step until a result has been reported (or fail after max_seconds of sim time)."""
    for _ in range(round(max_seconds / core.dt)):
        core.step()
        if results:
            return
    raise AssertionError(f"no result after {max_seconds} s of sim time")


def footprint_clear(scene: Scene, x: float, y: float, margin: float) -> bool:
    """Whether a disc of radius margin at (x, y) stays clear of every furniture and container footprint."""
    boxes = [*scene.furniture, *scene.containers]
    for b in boxes:
        corners = box_corners_xy(b.center, b.size, b.yaw)
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        if lo[0] - margin < x < hi[0] + margin and lo[1] - margin < y < hi[1] + margin:
            return False
    room = scene.room
    return margin < x < room.size_x - margin and margin < y < room.size_y - margin


def arm_ik(seed: np.ndarray, T_base_target: np.ndarray, steps: int = 100) -> np.ndarray:
    """Arm angles that put the tool at a pose given in the base frame (placo, base fixed)."""
    pw = solve_arm(seed, T_base_target, steps)
    assert np.linalg.norm(pw.get_T_world_frame(EE_LINK)[:3, 3] - T_base_target[:3, 3]) < 1e-3
    return np.array([pw.get_joint(n) for n in ARM_JOINTS])


def stand_at_handle(core: SimCore, container: str) -> np.ndarray:
    """Teleport the base in front of a closed door's handle, facing +x, with the tool on the handle."""
    handle = core.sim.door_handle_pose(container)[:3, 3]
    target = np.eye(4)
    target[:3, :3] = R_FORWARD
    target[:3, 3] = (REACH, 0.0, handle[2])
    q = arm_ik(np.array(ARM_HOME), target)
    core.sim.robot.set_base_pose(handle[0] - REACH, handle[1], 0.0)
    core.sim.robot.set_arm_positions(q)
    run(core, 0.04)
    return q


def door_body(core: SimCore, container: str) -> dart.dynamics.BodyNode:
    """The door leaf's body node."""
    return core.sim.world.getSkeleton(f"door:{container}").getBodyNode(0)


def push_handle(core: SimCore, container: str, newtons: float) -> Callable[[], None]:
    """A per-step action pushing the handle outward (along the leaf's normal) with a force."""
    body = door_body(core, container)
    offset = core.sim.hinges[container].T_hinge_handle[:3, 3]
    force = np.array([0.0, newtons, 0.0])  # hinge frame y points out of the container

    def apply() -> None:
        body.addExtForce(force, offset, True, True)

    return apply


# ---------------------------------------------------------------------------------------------- base


def test_base_follows_l_shaped_path(core: SimCore, scene: Scene) -> None:
    path = np.array([[1.7, 3.05, 0.0], [1.7, 2.2, math.pi]])
    for x, y, _ in path:
        assert footprint_clear(scene, x, y, ROBOT_RADIUS + 0.1)
    x0, y0, _ = core.sim.robot.base_pose()
    assert (x0, y0) == pytest.approx((scene.dock.x, scene.dock.y))
    length = float(np.sum(np.linalg.norm(np.diff(np.vstack([[x0, y0], path[:, :2]]), axis=0), axis=1)))
    assert 1.3 < length < 1.6
    results: list[JobResult] = []
    core.follow_path(path, 0.5, 1.5, results.append)
    assert core.busy
    run_until_done(core, results, 20.0)
    (res,) = results
    assert res.success, res.message
    assert res.message == "path completed"
    assert not core.busy
    x, y, yaw = core.sim.robot.base_pose()
    assert math.hypot(x - 1.7, y - 2.2) < 0.03
    assert abs(math.remainder(yaw - math.pi, 2 * math.pi)) < math.radians(2.0)
    assert res.values["distance"] == pytest.approx(length, abs=0.08)
    assert res.values["turned"] > math.pi  # +pi/2 at the corner and -pi/2 toward the last yaw, at least
    assert 0.0 < res.end_time == pytest.approx(core.time)
    run(core, 0.2)  # stopped: no drift after the end
    assert core.sim.robot.base_pose() == pytest.approx((x, y, yaw), abs=1e-6)


def test_new_base_command_preempts(core: SimCore) -> None:
    first: list[JobResult] = []
    second: list[JobResult] = []
    core.follow_path(np.array([[2.0, 3.1, 0.0]]), 0.5, 1.5, first.append)
    run(core, 0.5)
    assert not first
    core.follow_path(np.array([[1.5, 3.0, 0.0]]), 0.5, 1.5, second.append)
    (res,) = first
    assert not res.success
    assert "preempted" in res.message
    assert res.values["distance"] > 0.0
    assert res.end_time == pytest.approx(0.5)
    assert core.busy
    run_until_done(core, second, 15.0)
    assert second[0].success, second[0].message
    assert len(first) == 1


def test_reset_cancels_jobs_and_returns_to_dock(
    core: SimCore, scene: Scene, arrangement: Arrangement
) -> None:
    stand_at_handle(core, "fridge")
    assert core.grasp_door("fridge").success
    results: dict[str, list[JobResult]] = {"base": [], "arm": [], "gripper": []}
    core.follow_path(np.array([[3.0, 0.77, 0.0]]), 0.5, 1.5, results["base"].append)
    q = core.sim.robot.arm_positions()
    core.follow_trajectory(list(ARM_JOINTS), np.array([5.0]), q[None, :] + 0.3, 0.01, results["arm"].append)
    core.move_gripper(0.0, results["gripper"].append)
    core.sim.set_door_angle("microwave", 1.0)
    run(core, 0.2)
    assert core.busy and core.time > 0.1
    core.reset(scene, arrangement)
    for channel, got in results.items():
        assert len(got) == 1, channel
        assert not got[0].success
        assert "reset" in got[0].message
    assert not core.busy
    assert core.time == 0.0
    assert core.grasp is None
    assert core.sim.robot.base_pose() == pytest.approx((scene.dock.x, scene.dock.y, scene.dock.yaw))
    np.testing.assert_allclose(core.sim.robot.arm_positions(), ARM_TUCK, atol=1e-12)  # rests tucked
    assert all(a == 0.0 for a in core.sim.door_angles().values())
    run(core, 0.5)  # nothing left running, the robot stays put
    assert core.sim.robot.base_pose() == pytest.approx((scene.dock.x, scene.dock.y, scene.dock.yaw), abs=1e-6)
    assert all(len(got) == 1 for got in results.values())
    far = core.grasp_door("fridge")
    assert not far.success and "out of reach" in far.message


# ---------------------------------------------------------------------------------------------- arm and gripper


def test_arm_trajectory_reaches_goal(core: SimCore) -> None:
    home = np.array(ARM_HOME)
    mid = home + np.array([0.3, -0.2, 0.2, 0.1, 0.2, 0.3])
    goal = home + np.array([0.5, -0.3, 0.4, -0.1, 0.3, 0.6])
    names = list(reversed(ARM_JOINTS))  # any order of names
    positions = np.vstack([mid, goal])[:, ::-1]
    results: list[JobResult] = []
    start = core.time
    core.follow_trajectory(names, np.array([0.6, 1.2]), positions, 0.005, results.append)
    run_until_done(core, results, 5.0)
    (res,) = results
    assert res.success, res.message
    assert res.end_time > start
    assert res.end_time >= 1.2 - 1e-9
    assert res.end_time < 1.2 + 1.0
    np.testing.assert_allclose(res.values["positions"], goal, atol=0.005)
    np.testing.assert_allclose(core.sim.robot.arm_positions(), goal, atol=0.005)
    run(core, 0.5)  # held there
    np.testing.assert_allclose(core.sim.robot.arm_positions(), goal, atol=0.005)


def test_arm_trajectory_rejects_bad_requests(core: SimCore) -> None:
    q = np.tile(np.array(ARM_HOME), (2, 1))
    with pytest.raises(ValueError, match="arm joints"):
        core.follow_trajectory(list(ARM_JOINTS[:5]), np.array([1.0, 2.0]), q[:, :5], 0.01, lambda r: None)
    with pytest.raises(ValueError, match="strictly increasing"):
        core.follow_trajectory(list(ARM_JOINTS), np.array([2.0, 1.0]), q, 0.01, lambda r: None)
    for times, positions in ((np.array([1.0, np.nan]), q), (np.array([1.0, 2.0]), q * np.nan),
                             (np.array([1.0, 1e308]), q), (np.array([-1.0, 1.0]), q)):
        with pytest.raises(ValueError, match="finite|lie in"):
            core.follow_trajectory(list(ARM_JOINTS), times, positions, 0.01, lambda r: None)
    with pytest.raises(ValueError, match="tolerance"):
        core.follow_trajectory(list(ARM_JOINTS), np.array([1.0, 2.0]), q, float("nan"), lambda r: None)
    assert not core.busy


def test_gripper_moves_to_opening(core: SimCore) -> None:
    results: list[JobResult] = []
    core.move_gripper(0.015, results.append)
    run_until_done(core, results, 3.0)
    (res,) = results
    assert res.success, res.message
    assert res.message == "opening reached"
    assert res.values["opening"] == pytest.approx(0.015, abs=0.0015)
    np.testing.assert_allclose(core.sim.robot.finger_positions(), 0.015, atol=0.0015)
    assert 0.0 < res.end_time < 1.5
    with pytest.raises(ValueError, match="outside"):
        core.move_gripper(0.2, results.append)
    with pytest.raises(ValueError, match="outside"):
        core.move_gripper(-0.01, results.append)
    with pytest.raises(ValueError, match="outside"):
        core.move_gripper(float("nan"), results.append)


# ---------------------------------------------------------------------------------------------- doors


def test_door_opens_under_handle_force_and_stays(core: SimCore) -> None:
    sim = core.sim
    # look at the fridge from in front of it, clear of the door's swing
    sim.robot.set_base_pose(3.35, 0.95, 0.0)
    before = run(core, 0.2)
    assert sim.door_angles()["fridge"] == pytest.approx(0.0, abs=1e-9)
    frame0 = next(r.camera for r in reversed(before) if r.camera is not None)
    # a ray near the door's free edge hits the closed leaf
    origin, direction = np.array([4.0, 0.8, 1.3]), np.array([[1.0, 0.0, 0.0]])
    hit = core.caster.cast(origin, direction)
    assert core.caster.solids[int(hit.index[0])].name == "fridge/door"
    closed_distance = float(hit.distance[0])
    assert closed_distance == pytest.approx(0.75, abs=1e-6)
    leaf0 = next(s.pose for s in sim.solids() if s.name == "fridge/door")

    pushing = run(core, 0.3, push_handle(core, "fridge", 12.0))  # the damped door needs a firmer push
    pushed = sim.door_angles()["fridge"]
    assert 0.05 < pushed < sim.hinges["fridge"].max_angle
    coast = []
    for _ in range(30):  # 3 s without any force
        run(core, 0.1)
        coast.append(sim.door_angles()["fridge"])
    assert all(b >= a - 1e-9 for a, b in zip([pushed, *coast], coast, strict=False))  # no spring back
    assert coast[-1] - coast[-6] < 0.03  # settled
    assert abs(sim.door_joints["fridge"].getVelocity(0)) < 0.05
    final = coast[-1]
    assert 0.3 < final < sim.hinges["fridge"].max_angle
    assert sim.door_angles()["cabinet_0"] == 0.0 and sim.door_angles()["microwave"] == 0.0

    leaf1 = next(s.pose for s in sim.solids() if s.name == "fridge/door")
    assert not np.allclose(leaf0, leaf1)
    expected_leaf = door_pose(sim.hinges["fridge"], final)[0]
    np.testing.assert_allclose(leaf1, expected_leaf, atol=1e-9)
    frames = [r.camera for r in pushing + run(core, 0.2) if r.camera is not None]
    assert frames
    # the sensors' ray caster follows the door: the same ray now passes the open leaf into the fridge
    hit = core.caster.cast(origin, direction)
    assert core.caster.solids[int(hit.index[0])].name != "fridge/door"
    assert float(hit.distance[0]) > closed_distance + 0.05
    fresh = BatchRaycaster(sim.solids()).cast(origin, direction)
    assert float(fresh.distance[0]) == pytest.approx(float(hit.distance[0]), abs=1e-6)
    # and so does the camera
    d0, d1 = frame0.depth, frames[-1].depth
    changed = np.abs(np.nan_to_num(d1, nan=0.0) - np.nan_to_num(d0, nan=0.0)) > 0.05
    assert changed.mean() > 0.05


def track_door(core: SimCore, container: str, seconds: float, before: Callable[[], None]) -> list[float]:
    """Door angle after each step while stepping with a per-step action."""
    angles = []
    for _ in range(round(seconds / core.dt)):
        before()
        core.step()
        angles.append(core.sim.door_angles()[container])
    return angles


@pytest.mark.parametrize("container", ["fridge", "cabinet_0", "microwave"])
def test_every_door_swings_freely_within_limits(core: SimCore, container: str) -> None:
    sim = core.sim
    hinge = sim.hinges[container]
    opening = track_door(core, container, 1.5, push_handle(core, container, 20.0))
    assert opening[100] > 0.3  # no contact with its own (or a neighbour's) panels holds it back
    assert max(opening) <= hinge.max_angle + 1e-6
    assert opening[-1] == pytest.approx(hinge.max_angle, abs=1e-3)
    contacts = sim.world.getLastCollisionResult().getContacts()
    pairs = {(c.collisionObject1.getShapeFrame().getName(), c.collisionObject2.getShapeFrame().getName())
             for c in contacts}
    assert not {p for p in pairs if any(n.endswith(("/door", "/handle")) for n in p)}
    sim.solids()  # the scene accepts the angle reached at the stop
    closing = track_door(core, container, 1.5, push_handle(core, container, -20.0))
    assert min(closing) >= -1e-6
    assert closing[-1] == pytest.approx(0.0, abs=1e-3)
    sim.solids()
    assert all(a == 0.0 for n, a in sim.door_angles().items() if n != container)


def test_grasp_far_from_handle_fails(core: SimCore) -> None:
    res = core.grasp_door("fridge")
    assert not res.success
    assert "out of reach" in res.message
    assert res.values["door_angle"] == 0.0
    assert core.grasp is None
    with pytest.raises(ValueError, match="no container"):
        core.grasp_door("oven")
    release = core.release_door()
    assert not release.success and "not holding" in release.message


def test_grasp_pull_and_release_door(core: SimCore) -> None:
    sim = core.sim
    q0 = stand_at_handle(core, "fridge")
    tool = sim.robot.frame_pose(EE_LINK)
    assert np.linalg.norm(tool[:3, 3] - sim.door_handle_pose("fridge")[:3, 3]) < core.settings.grasp_radius
    res = core.grasp_door("fridge")
    assert res.success, res.message
    assert "fridge" in res.message
    assert core.grasp is not None
    twice = core.grasp_door("fridge")
    assert not twice.success and "already holding the fridge" in twice.message
    other = core.grasp_door("cabinet_0")
    assert not other.success and "already holding" in other.message

    # pull the handle along the door's arc with the arm
    hinge = sim.hinges["fridge"]
    T_base = se2_matrix(*sim.robot.base_pose())
    T_tool_handle = np.linalg.inv(tool) @ door_pose(hinge, 0.0)[1]
    times, waypoints, q = [1.0, 2.0, 3.0], [], q0
    for angle in (0.1, 0.2, 0.3):
        T_world_tool = door_pose(hinge, angle)[1] @ np.linalg.inv(T_tool_handle)
        q = arm_ik(q, np.linalg.inv(T_base) @ T_world_tool)
        waypoints.append(q)
    results: list[JobResult] = []
    core.follow_trajectory(list(ARM_JOINTS), np.array(times), np.array(waypoints), 0.01, results.append)
    run_until_done(core, results, 6.0)
    assert results[0].success, results[0].message
    opened = sim.door_angles()["fridge"]
    assert opened == pytest.approx(0.3, abs=0.03)
    gap = np.linalg.norm(sim.robot.frame_pose(EE_LINK)[:3, 3] - sim.door_handle_pose("fridge")[:3, 3])
    assert gap < 0.01  # the handle stayed in the hand

    released = core.release_door()
    assert released.success and "released the fridge" in released.message
    assert released.values["door_angle"] == pytest.approx(opened)
    assert core.grasp is None
    run(core, 1.0)  # the door stays where it was left
    assert sim.door_angles()["fridge"] == pytest.approx(opened, abs=0.02)
    again = core.release_door()
    assert not again.success


# ---------------------------------------------------------------------------------------------- sensors


def test_sensor_readings_at_configured_rates(core: SimCore, settings: SimBridgeSettings) -> None:
    readings = run(core, 1.0)
    assert readings[-1].time == pytest.approx(1.0)
    counts = {
        "laser": sum(r.scans is not None for r in readings),
        "camera": sum(r.camera is not None for r in readings),
        "joints": sum(r.joints for r in readings),
        "clock": sum(r.clock for r in readings),
        "truth": sum(r.truth for r in readings),
    }
    rates = {
        "laser": settings.laser.rate_hz, "camera": settings.camera.rate_hz, "joints": settings.joint_state_hz,
        "clock": settings.clock_hz, "truth": settings.truth_hz,
    }
    for name, rate in rates.items():
        assert abs(counts[name] - rate) <= 1, (name, counts[name], rate)
    scan_times = np.array([r.time for r in readings if r.scans is not None])
    np.testing.assert_allclose(np.diff(scan_times), 1.0 / settings.laser.rate_hz, atol=2 * core.dt)

    laser = settings.laser
    for r in readings:
        if r.scans is None:
            continue
        assert set(r.scans) == {"scan_front", "scan_rear"}
        for ranges in r.scans.values():
            assert ranges.shape == (laser.num_rays,) and ranges.dtype == np.float32
            finite = np.isfinite(ranges)
            assert finite.mean() > 0.95  # the room is closed and smaller than the range
            assert np.all(ranges[finite] >= laser.range_min) and np.all(ranges[finite] <= laser.range_max)

    cam = settings.camera
    frames = [r for r in readings if r.camera is not None]
    for r in frames:
        assert r.camera_pose is not None and r.camera_pose.shape == (4, 4)
        assert r.camera.color.shape == (cam.height, cam.width, 3) and r.camera.color.dtype == np.uint8
        assert r.camera.depth.shape == (cam.height, cam.width) and r.camera.depth.dtype == np.float32
        assert r.camera.labels.shape == (cam.height, cam.width) and r.camera.labels.dtype == np.uint16
        depth = r.camera.depth[np.isfinite(r.camera.depth)]
        assert depth.size > 0.9 * cam.width * cam.height
        assert np.all(depth >= cam.near) and np.all(depth <= cam.far)


def test_joint_state_and_link_transforms(core: SimCore) -> None:
    run(core, 0.1)
    names, positions, velocities = core.joint_state()
    assert names == [*ARM_JOINTS, *FINGER_JOINTS, *WHEEL_JOINTS]
    np.testing.assert_allclose(positions[:6], ARM_TUCK, atol=1e-3)
    np.testing.assert_allclose(positions[6:8], 0.04, atol=1e-3)
    assert velocities.shape == positions.shape
    moving = core.link_transforms(moving=True)
    fixed = core.link_transforms(moving=False)
    children = {c for _, c, _ in moving}
    assert {"arm_link_1", "arm_link_6"} <= children
    assert EE_LINK in {c for _, c, _ in fixed}
    for _, _, T in moving + fixed:
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)


def test_diverged_physics_stops_the_robot_and_fails_the_running_job(core: SimCore, caplog) -> None:
    results: list[JobResult] = []
    q = core.sim.robot.arm_positions()
    core.follow_trajectory(list(ARM_JOINTS), np.array([2.0]), q[None, :] + 0.3, 0.01, results.append)
    run(core, 0.2)
    q_before = core.sim.robot.arm_positions()
    world, skeleton = core.sim.world, core.sim.robot.skeleton

    class Exploding:
        """The world, whose next step leaves the robot's joints non-finite (as a blown-up contact does)."""

        def __getattr__(self, name: str):
            return getattr(world, name)

        def step(self) -> None:
            world.step()
            skeleton.setPositions(np.full(skeleton.getNumDofs(), np.nan))

    core.sim.world = Exploding()  # type: ignore[assignment]
    try:
        with caplog.at_level("ERROR"):
            core.step()
    finally:
        core.sim.world = world
    (res,) = results
    assert not res.success and "diverged" in res.message
    assert "physics diverged" in caplog.text
    assert np.isfinite(core.sim.robot.skeleton.getPositions()).all()
    np.testing.assert_allclose(core.sim.robot.arm_positions(), q_before, atol=0.05)
