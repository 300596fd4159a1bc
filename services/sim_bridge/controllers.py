"""Robot-driver controllers, pure numpy: base path following, arm trajectories, gripper.

Each controller is fed the measured state every physics step and returns a command; it says
when it is done and whether it succeeded, as a driver's action server would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

REVERSE_ABOVE = 2.0  # rad: heading error beyond which a near last waypoint counts as behind the base


def wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass
class Outcome:
    """How a controller ended."""

    success: bool
    message: str


@dataclass
class PathFollower:
    """Drives a unicycle base through waypoints (x, y, yaw): turn toward each, drive, align at the end.

    A waypoint is reached within `position_tolerance`; the final yaw within `yaw_tolerance`. A last
    waypoint within `reverse_within` and behind the base is reached backing up (no turn on the spot).
    Speeding up is limited to `linear_accel` and `angular_accel` (a base that jumps to full turn rate
    in one step rotates 0.15 rad between two scans, more than scan matching from a standing start
    reliably recovers); slowing down is not limited. The controller gives up after `timeout` seconds
    of sim time.
    """

    waypoints: np.ndarray
    max_linear: float = 0.5
    max_angular: float = 1.5
    position_tolerance: float = 0.01
    yaw_tolerance: float = math.radians(0.5)
    heading_gain: float = 3.0
    turn_in_place_above: float = 0.35
    linear_accel: float = 1.0  # m/s²
    angular_accel: float = 3.0  # rad/s²
    reverse_within: float = 0.6  # m: a last waypoint this near and behind the base is reached backing up
    timeout: float = 60.0
    index: int = 0
    elapsed: float = 0.0
    distance: float = 0.0
    turned: float = 0.0
    outcome: Outcome | None = None
    _last: tuple[float, float, float] | None = None
    _sent: tuple[float, float] = (0.0, 0.0)
    _backing: bool | None = None

    def __post_init__(self) -> None:
        self.waypoints = np.asarray(self.waypoints, dtype=float).reshape(-1, 3)
        if len(self.waypoints) == 0:
            raise ValueError("a path needs at least one pose")

    def command(self, x: float, y: float, yaw: float, dt: float) -> tuple[float, float]:
        """Body velocity command (v, w) for the measured pose; sets `outcome` when done."""
        v, w = self._desired(x, y, yaw, dt)
        self._sent = (_ramp(self._sent[0], v, self.linear_accel * dt), _ramp(self._sent[1], w, self.angular_accel * dt))
        return self._sent

    def _desired(self, x: float, y: float, yaw: float, dt: float) -> tuple[float, float]:
        """The velocity the path asks for now, before the acceleration limits."""
        self._account(x, y, yaw)
        self.elapsed += dt
        if self.elapsed > self.timeout:
            self.outcome = Outcome(False, f"timed out after {self.timeout:.1f} s at waypoint {self.index}")
            return 0.0, 0.0
        last = len(self.waypoints) - 1
        while True:
            tx, ty, tyaw = self.waypoints[self.index]
            dist = math.hypot(tx - x, ty - y)
            if dist > self.position_tolerance:
                break
            if self.index < last:
                self.index += 1
                continue
            yaw_err = wrap(tyaw - yaw)
            if abs(yaw_err) <= self.yaw_tolerance:
                self.outcome = Outcome(True, "path completed")
                return 0.0, 0.0
            return 0.0, self._turn(yaw_err, dt)
        heading_err = wrap(math.atan2(ty - y, tx - x) - yaw)
        if self.index == last and self._backing is None:  # decided once per leg: no flip-flop near the goal
            self._backing = dist <= self.reverse_within and abs(heading_err) > REVERSE_ABOVE
        backward = bool(self._backing) and self.index == last
        if backward:  # a short last leg behind the base: back up to it instead of turning around
            heading_err = wrap(heading_err - math.pi)
        w = self._turn(heading_err, dt)
        if abs(heading_err) > self.turn_in_place_above:
            return 0.0, w
        slow_down = dist if self.index == last else max(dist, 0.3)
        v = max(min(self.max_linear, _stopping_speed(slow_down, self.linear_accel, dt)) * math.cos(heading_err), 0.0)
        return (-v if backward else v), w

    def _turn(self, err: float, dt: float) -> float:
        """Turn rate toward a heading: proportional, but never slower than a stop at `angular_accel`
        allows (a proportional turn creeps through its last degrees), saturated, no overshoot within a step."""
        rate = max(self.heading_gain * abs(err), _stopping_speed(abs(err), self.angular_accel, dt))
        return math.copysign(min(rate, self.max_angular), err)

    def _account(self, x: float, y: float, yaw: float) -> None:
        if self._last is not None:
            lx, ly, lyaw = self._last
            self.distance += math.hypot(x - lx, y - ly)
            self.turned += abs(wrap(yaw - lyaw))
        self._last = (x, y, yaw)


def _stopping_speed(distance: float, decel: float, dt: float) -> float:
    """The speed from which braking at `decel` stops within `distance`, and that does not pass it in one step."""
    return min(math.sqrt(2.0 * decel * distance), distance / dt)


def _ramp(current: float, wanted: float, step: float) -> float:
    """`wanted`, but speeding up from `current` by at most `step` (slowing down and reversing at once)."""
    if wanted * current < 0.0 or abs(wanted) <= abs(current):
        return wanted if wanted * current >= 0.0 else float(np.clip(wanted, -step, step))
    return current + float(np.clip(wanted - current, -step, step))


@dataclass
class TrajectoryFollower:
    """Follows a joint trajectory: positions interpolated linearly in time between points.

    Done when the time of the last point has passed and every joint is within `tolerance`
    of it; fails if that has not happened `settle_time` seconds after the last point.
    """

    times: np.ndarray
    positions: np.ndarray
    start: np.ndarray
    tolerance: float = 0.01
    settle_time: float = 2.0
    elapsed: float = 0.0
    outcome: Outcome | None = None

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=float)
        self.positions = np.asarray(self.positions, dtype=float)
        if self.positions.ndim != 2 or len(self.times) != len(self.positions) or len(self.times) == 0:
            raise ValueError("a trajectory needs one or more points with a time and positions each")
        if np.any(np.diff(self.times) <= 0) or self.times[0] < 0:
            raise ValueError("trajectory times must be >= 0 and strictly increasing")
        self._knots = np.concatenate([[0.0], self.times]) if self.times[0] > 0 else self.times
        first = [self.start] if self.times[0] > 0 else []
        self._values = np.vstack([*first, self.positions])

    def setpoint(self, t: float) -> np.ndarray:
        """Desired positions at time t after the start (linear interpolation as np.interp, all joints at once)."""
        knots, values = self._knots, self._values
        if t < knots[0]:
            return values[0].copy()
        if t >= knots[-1]:
            return values[-1].copy()
        j = int(np.searchsorted(knots, t, side="right")) - 1
        if knots[j] == t:
            return values[j].copy()
        slope = (values[j + 1] - values[j]) / (knots[j + 1] - knots[j])
        return slope * (t - knots[j]) + values[j]

    def command(self, q: np.ndarray, dt: float) -> np.ndarray:
        """Position setpoint for the measured positions; sets `outcome` when done."""
        self.elapsed += dt
        goal = self.positions[-1]
        if self.elapsed >= self.times[-1]:
            err = float(np.max(np.abs(np.asarray(q) - goal)))
            if err <= self.tolerance:
                self.outcome = Outcome(True, "trajectory completed")
            elif self.elapsed > self.times[-1] + self.settle_time:
                self.outcome = Outcome(False, f"goal not reached: max joint error {err:.4f} rad")
        return self.setpoint(self.elapsed)


@dataclass
class GripperMover:
    """Moves both fingers to an opening; done when reached, or when the fingers stop (an object)."""

    target: float
    tolerance: float = 0.001
    stall_time: float = 0.3
    timeout: float = 3.0
    elapsed: float = 0.0
    outcome: Outcome | None = None
    _history: list[float] = field(default_factory=list)

    def command(self, opening: float, dt: float) -> float:
        """Finger setpoint for the measured opening; sets `outcome` when done."""
        self.elapsed += dt
        self._history.append(opening)
        if abs(opening - self.target) <= self.tolerance:
            self.outcome = Outcome(True, "opening reached")
        else:
            window = max(2, int(self.stall_time / dt))
            recent = self._history[-window:]
            if self.elapsed > self.stall_time and len(recent) == window and np.ptp(recent) < 1e-5:
                self.outcome = Outcome(True, f"fingers stopped at {opening:.4f} m")
            elif self.elapsed > self.timeout:
                self.outcome = Outcome(False, f"opening {self.target:.3f} not reached in {self.timeout} s")
        return self.target
