"""The retreat off a released door handle: backing the tool off it, then a way home to the tucked rest."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np

from services.manipulation.clearance import FREE_CLEARANCE, arm_clear, arm_obstacles
from services.manipulation.handle_grasps import OPEN_OPENING, tool_target
from services.manipulation.ik import MIN_ELBOW_SIN, BasePose, arm_ik, singular
from services.manipulation.trajectory import MAX_JUMP, Trajectory, joint_path, timed
from services.manipulation.unreachable import Unreachable
from world.robot import ARM_HOME, ARM_TUCK
from world.scene import DoorHinge, Scene, door_pose

RETREAT_SLACK = (0.02, 0.1)  # m, rad of IK error a retreat waypoint may have (the hand holds nothing)
RETREAT_MOVES: tuple[tuple[tuple[str, float], ...], ...] = (  # ways off the released handle (m)
    (("back", 0.12),),
    (("back", 0.06), ("edge", 0.2)),
    (("back", 0.06), ("edge", 0.2), ("back", 0.15)),
    (("down", 0.12), ("edge", 0.25)),
    (("down", 0.12), ("edge", 0.25), ("back", 0.15)),
    (("down", 0.12),),
)
STOW_ORDERS = (  # joint groups (by index) moved to the home angles one after another, in these orders
    ((1,), (0,), (2,), (3, 4, 5)), ((2,), (1,), (0,), (3, 4, 5)), ((0,), (1,), (2,), (3, 4, 5)),
)


def _solve_chain(targets: Sequence[np.ndarray], base_pose: BasePose, seed: np.ndarray, what: str,
                 free_hand: bool = False) -> list[np.ndarray]:
    """IK of a Cartesian waypoint chain, each solved from the previous solution. With `free_hand` (nothing
    held, e.g. backing off a released handle) a waypoint may be off by RETREAT_SLACK and near the wrist
    singularity, which only locks a held door."""
    ik, out, q = arm_ik(), [], seed
    for i, T in enumerate(targets):
        res = ik.solve(T, base_pose, seeds=[q])
        ok = res.success or (free_hand and res.position_error <= RETREAT_SLACK[0]
                             and res.orientation_error <= RETREAT_SLACK[1])
        if not ok:
            raise Unreachable(f"{what}: waypoint {i} not reachable (off by {res.position_error:.3f} m, "
                              f"{res.orientation_error:.3f} rad)")
        if float(np.max(np.abs(res.q - q))) > MAX_JUMP:
            raise Unreachable(f"{what}: waypoint {i} needs a joint jump of {np.max(np.abs(res.q - q)):.2f} rad")
        near_elbow = abs(math.sin(float(res.q[2]))) < MIN_ELBOW_SIN
        if near_elbow if free_hand else singular(res.q):
            raise Unreachable(f"{what}: waypoint {i} is near a singularity")
        out.append(res.q)
        q = res.q
    return out


def _retreat_targets(hinge: DoorHinge, angle: float, T_hold: np.ndarray,
                     moves: Sequence[tuple[str, float]]) -> list[np.ndarray]:
    """Tool poses of a piecewise straight retreat: 'back' along the tool axis, 'edge' past the door's free
    edge, 'down' along the bar; 4 points per piece."""
    leaf_x = door_pose(hinge, angle)[0][:3, 0]
    dirs = {"back": -T_hold[:3, 2], "edge": leaf_x, "down": np.array([0.0, 0.0, -1.0])}
    out, p = [], T_hold[:3, 3].copy()
    for direction, distance in moves:
        start = p.copy()
        for d in np.linspace(0.0, distance, 5)[1:]:
            T = T_hold.copy()
            T[:3, 3] = start + dirs[direction] * d
            out.append(T)
        p = out[-1][:3, 3]
    return out


def _home_paths(q: np.ndarray) -> Iterator[list[np.ndarray]]:
    """Joint-space ways to the tucked rest: through home (straight, folding the arm before turning the
    shoulder, or turning first), then one joint group after another."""
    home, tuck = np.array(ARM_HOME), np.array(ARM_TUCK)
    stow = joint_path(home, tuck)
    yield joint_path(q, home) + stow
    for fold in (home, tuck):
        folded, turned = fold.copy(), fold.copy()
        folded[0] = q[0]
        turned[0] = home[0]
        yield joint_path(q, folded) + joint_path(folded, turned) + joint_path(turned, home) + stow
    turned = q.copy()
    turned[0] = home[0]
    yield joint_path(q, turned) + joint_path(turned, home) + stow
    for order in STOW_ORDERS:  # home a joint group at a time (off a door held far out), then to the rest
        path, at = [], np.asarray(q, dtype=float)
        for joints in order:
            nxt = at.copy()
            nxt[list(joints)] = home[list(joints)]
            path += joint_path(at, nxt)
            at = nxt
        yield path + stow


def retreat_path(hinge: DoorHinge, base_pose: BasePose, q_held: np.ndarray, angle: float, T_handle_tool: np.ndarray,
             obstacles: Sequence[tuple[np.ndarray, Sequence[float]]]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Back the tool off the released handle (and around the door's edge if needed), then go home."""
    T_hold = tool_target(hinge, angle, T_handle_tool)
    problems = []
    for moves in RETREAT_MOVES:
        targets = _retreat_targets(hinge, angle, T_hold, moves)
        try:
            back_q = _solve_chain(targets, base_pose, q_held, f"{hinge.container}: retreat from the handle",
                                  free_hand=True)
        except Unreachable as e:
            problems.append(str(e))
            continue
        if not all(arm_clear(q, base_pose, hinge, angle, obstacles, OPEN_OPENING, FREE_CLEARANCE) for q in back_q):
            problems.append(f"{hinge.container}: the arm would hit the door backing off the handle at {angle:.2f} rad")
            continue
        for home in _home_paths(back_q[-1]):
            if all(arm_clear(q, base_pose, hinge, angle, obstacles, OPEN_OPENING, FREE_CLEARANCE) for q in home):
                return back_q, home
        problems.append(f"{hinge.container}: the arm would hit the door on its way back home at {angle:.2f} rad")
    raise Unreachable("; ".join(dict.fromkeys(problems)))


def retreat_from(hinge: DoorHinge, base_pose: BasePose, q_now: np.ndarray, angle: float,
                 scene: Scene | None = None) -> Trajectory:
    """The retreat off a just released handle planned from where the arm is (its measured angles) and the
    door's measured angle: the held arm settles a little off its plan, and a retreat planned from the plan
    would drag the door with the fingers."""
    q = np.asarray(q_now, dtype=float)
    obstacles = arm_obstacles(scene, hinge, base_pose)
    T_handle_tool = np.linalg.inv(door_pose(hinge, angle)[1]) @ arm_ik().forward(q, base_pose)
    back_q, home = retreat_path(hinge, base_pose, q, angle, T_handle_tool, obstacles)
    return timed([*back_q, *home], q, [0.3] * len(back_q) + [0.0] * len(home))
