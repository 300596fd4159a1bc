"""Closer looks: the wrist camera brought near a surface, clear of the furniture, and what it sees from there."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.manipulation.clearance import arm_samples
from services.manipulation.ik import arm_ik
from services.manipulation.look import DWELL, LOOK_DISTANCES, SURFACE_MARGIN, look_plan
from services.manipulation.scan_poses import scan_configuration
from services.manipulation.unreachable import Unreachable
from services.planner.layout import HomeLayout
from services.sim_bridge.core import JobResult, SimCore
from services.sim_bridge.sensors import render_rgbd
from support.episodes import fixed_arrangement
from world.robot import ARM_TUCK, CAMERA_OPTICAL_FRAME
from world.scene import Scene
from world.vocabulary import LABEL_STRIDE, class_id


def facing(scene: Scene, receptacle: str, off: float) -> tuple[float, float, float]:
    """A base pose `off` m in front of a receptacle's front edge, facing it."""
    rec = scene.receptacle(receptacle)
    fx, fy = rec.front_xy()
    c, s = math.cos(rec.yaw), math.sin(rec.yaw)
    return fx + c * off, fy + s * off, math.atan2(-s, -c)


def spoon_pixels(core: SimCore) -> dict[int, int]:
    """Pixels of each spoon in a frame of the wrist camera where it is now."""
    T = core.sim.robot.frame_pose(CAMERA_OPTICAL_FRAME)
    labels = render_rgbd(core.caster, None, T, core.camera_spec).labels
    values, counts = np.unique(labels[labels // LABEL_STRIDE == class_id("spoon")], return_counts=True)
    return {int(v % LABEL_STRIDE): int(n) for v, n in zip(values, counts, strict=True)}


def follow(core: SimCore, traj) -> None:
    results: list[JobResult] = []
    core.follow_trajectory(traj.names, traj.times, traj.positions, 0.01, results.append)
    for _ in range(round((traj.duration + 5.0) / core.dt)):
        core.step()
        if results:
            break
    assert results and results[0].success, results


@pytest.mark.parametrize("receptacle", ["table_top", "sink", "stove_burner", "garbage_can"])
def test_a_look_aims_the_camera_at_the_surface_from_close_and_keeps_the_arm_above_it(scene: Scene,
                                                                                   receptacle: str) -> None:
    pose, rec = facing(scene, receptacle, 0.6), scene.receptacle(receptacle)
    plan = look_plan(scene, receptacle, pose, np.array(ARM_TUCK))
    times = plan.trajectory.times
    assert plan.trajectory.positions.shape == (len(times), 6) and np.all(np.diff(times) > 0)
    assert times[-1] - times[-2] == pytest.approx(DWELL)  # it holds still there
    T = arm_ik().forward(plan.q, pose, CAMERA_OPTICAL_FRAME)
    to_target = plan.target - T[:3, 3]
    distance = float(np.linalg.norm(to_target))
    assert min(LOOK_DISTANCES) - 0.01 <= distance <= max(LOOK_DISTANCES) + 0.01
    assert float(np.dot(T[:3, 2], to_target / distance)) > math.cos(math.radians(2))  # the optical axis on it
    assert plan.target[2] == pytest.approx(rec.bottom)
    c, s = math.cos(rec.yaw), math.sin(rec.yaw)
    for q in plan.trajectory.positions:  # no part of the arm low over the surface, on the way or there
        pts, radii = arm_samples(q, pose)
        d = pts[:, :2] - np.asarray(rec.center[:2])
        inside = (np.abs(c * d[:, 0] + s * d[:, 1]) <= rec.size[0] / 2) & (np.abs(-s * d[:, 0] + c * d[:, 1])
                                                                            <= rec.size[1] / 2)
        assert np.all(pts[inside, 2] - radii[inside] >= rec.bottom + SURFACE_MARGIN - 1e-9)


def test_a_second_steeper_view_looks_at_the_far_half_and_each_view_holds_still(scene: Scene) -> None:
    pose = facing(scene, "stove_burner", 0.6)
    plan = look_plan(scene, "stove_burner", pose, np.array(ARM_TUCK))
    assert len(plan.views) == 2
    near, far = plan.views
    base = np.array(pose[:2])
    assert np.linalg.norm(far.target[:2] - base) > np.linalg.norm(near.target[:2] - base)  # the far half

    def pitch(v) -> float:
        d = v.target - v.camera
        return math.atan2(-d[2], float(np.linalg.norm(d[:2])))

    assert pitch(far) > pitch(near)  # steeper: over what stands in front
    t, q = plan.trajectory.times, plan.trajectory.positions
    holds = [i for i in range(1, len(t)) if np.allclose(q[i], q[i - 1]) and t[i] - t[i - 1] == pytest.approx(DWELL)]
    assert len(holds) == 2 and np.allclose(q[holds[0]], near.q) and np.allclose(q[holds[1]], far.q)


def test_a_receptacle_out_of_reach_is_refused_with_the_reason(scene: Scene) -> None:
    dock = (scene.dock.x, scene.dock.y, scene.dock.yaw)
    with pytest.raises(Unreachable, match="look at table_top: no clear camera place within reach"):
        look_plan(scene, "table_top", dock, np.array(ARM_TUCK))


def test_a_closer_look_in_dart_shows_each_spoon_on_the_table_larger_than_the_viewpoints_scan(settings,
                                                                                             scene: Scene) -> None:
    core = SimCore(settings, scene, fixed_arrangement(scene))  # two spoons on the table
    vp = HomeLayout(scene).viewpoints["table_top"]
    core.sim.robot.set_base_pose(*vp.pose)
    core.sim.robot.set_arm_positions(scan_configuration(vp.scan))
    scanned = spoon_pixels(core)
    pose = facing(scene, "table_top", 0.6)
    core.sim.robot.set_base_pose(*pose)
    core.sim.robot.set_arm_positions(np.array(ARM_TUCK))
    plan = look_plan(scene, "table_top", pose, core.sim.robot.arm_positions())
    follow(core, plan.trajectory)  # the arm's controllers in DART, from tucked to the look
    np.testing.assert_allclose(core.sim.robot.arm_positions(), plan.q, atol=0.02)
    closer = spoon_pixels(core)
    assert set(closer) == set(scanned) and len(closer) == 2  # both spoons, seen from both places
    assert all(closer[i] > 2 * scanned[i] for i in closer), (scanned, closer)
