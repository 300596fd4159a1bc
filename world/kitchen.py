"""Procedural kitchens: counters along one or two walls, a table, appliances, cabinets and a dock."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from world.boxes import boxes_overlap, door_clear, point_box_distance, reachable_fronts
from world.habits import sample_habits
from world.scene import Container, Door, Furniture, Pose2D, Receptacle, Room, Scene

CORRIDOR = 0.9
COUNTER_HEIGHT = 0.9
COUNTER_DEPTH = 0.6
TABLE_HEIGHT = 0.75
WALL_HEIGHT = 2.4
WALL_THICKNESS = 0.1
DOOR_MAX_ANGLE = 1.9
SURFACE_CLEARANCE = 0.3
MAX_ATTEMPTS = 200


def _r(x: float) -> float:
    return round(float(x), 4)


def _cm(x: float) -> float:
    return round(float(x), 2)


def _v(*xs: float) -> tuple[float, float, float]:
    return (_r(xs[0]), _r(xs[1]), _r(xs[2]))


# -------------------------------------------------------------------------------------- layout helpers


@dataclass(frozen=True)
class Wall:
    """A wall seen from inside: `origin` at its left end, `u` along it, `n` into the room."""

    origin: tuple[float, float]
    u: tuple[float, float]
    n: tuple[float, float]
    length: float

    def point(self, s: float, depth: float) -> tuple[float, float]:
        """The floor point `s` along the wall and `depth` away from it."""
        return (self.origin[0] + self.u[0] * s + self.n[0] * depth,
                self.origin[1] + self.u[1] * s + self.n[1] * depth)

    @property
    def yaw(self) -> float:
        """Yaw of a box whose local +x faces the room from this wall."""
        return math.atan2(self.n[1], self.n[0])


def room_walls(size_x: float, size_y: float) -> list[Wall]:
    """The four walls counter-clockwise (south, east, north, west); each ends where the next begins."""
    return [
        Wall((0.0, 0.0), (1.0, 0.0), (0.0, 1.0), size_x),
        Wall((size_x, 0.0), (0.0, 1.0), (-1.0, 0.0), size_y),
        Wall((size_x, size_y), (-1.0, 0.0), (0.0, -1.0), size_x),
        Wall((0.0, size_y), (0.0, -1.0), (1.0, 0.0), size_y),
    ]


@dataclass
class Module:
    """One unit of a counter run: its kind, width along the wall and (once placed) its start."""

    kind: str
    width: float
    s: float = 0.0
    extra: dict[str, float] = field(default_factory=dict)


@dataclass
class _Builder:
    """Accumulates the parts of a scene while it is laid out."""

    rng: np.random.Generator
    furniture: list[Furniture] = field(default_factory=list)
    containers: list[Container] = field(default_factory=list)
    receptacles: list[Receptacle] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)

    def name(self, base: str) -> str:
        """A fresh name `base_i`."""
        i = self.counts.get(base, 0)
        self.counts[base] = i + 1
        return f"{base}_{i}"

    def hinge(self) -> str:
        """A random hinge side."""
        return "left" if self.rng.random() < 0.5 else "right"


def _box_on_wall(wall: Wall, s: float, width: float, depth: float, z0: float, height: float,
                 depth0: float = 0.0) -> tuple[tuple[float, float, float], tuple[float, float, float], float]:
    """Center, size and yaw of a box standing against a wall, its local +x facing the room."""
    x, y = wall.point(s + width / 2.0, depth0 + depth / 2.0)
    return _v(x, y, z0 + height / 2.0), _v(depth, width, height), wall.yaw


def _surface(name: str, kind: str, center: tuple[float, float, float], size: tuple[float, float, float],
             yaw: float, inset: float = 0.05, clearance: float = SURFACE_CLEARANCE) -> Receptacle:
    """A receptacle region lying on top of a box."""
    top = center[2] + size[2] / 2.0
    return Receptacle(name=name, kind=kind, center=_v(center[0], center[1], top + clearance / 2.0),
                      size=_v(size[0] - 2 * inset, size[1] - 2 * inset, clearance), yaw=yaw)


def _interior(name: str, c: Container, floor: float) -> Receptacle:
    """A receptacle region on a container's inner floor or shelf at height `floor` above its bottom."""
    sx, sy, sz = c.size
    t = c.wall
    m = 0.005
    height = sz - t - floor - m
    z = c.center[2] - sz / 2.0 + floor + height / 2.0
    return Receptacle(name=name, kind=c.kind, center=_v(c.center[0], c.center[1], z),
                      size=_v(sx - 2 * t - 2 * m, sy - 2 * t - 2 * m, height), yaw=c.yaw, container=c.name)


# -------------------------------------------------------------------------------------- modules


def _counter_color(rng: np.random.Generator) -> tuple[float, float, float]:
    base = np.array([0.86, 0.82, 0.74]) + rng.uniform(-0.08, 0.08, 3)
    return _v(*np.clip(base, 0, 1))


def _place_module(b: _Builder, wall: Wall, m: Module, color: tuple[float, float, float]) -> None:
    """Add the solids and receptacles of one counter-run module."""
    if m.kind in ("counter", "microwave_counter"):
        c, s, yaw = _box_on_wall(wall, m.s, m.width, COUNTER_DEPTH, 0.0, COUNTER_HEIGHT)
        b.furniture.append(Furniture(name=b.name("counter"), kind="counter", center=c, size=s, yaw=yaw,
                                     color=color))
        if m.kind == "microwave_counter":
            _place_microwave(b, wall, m)
    elif m.kind == "sink":
        c, s, yaw = _box_on_wall(wall, m.s, m.width, COUNTER_DEPTH, 0.0, 0.82)
        b.furniture.append(Furniture(name="sink", kind="sink", center=c, size=s, yaw=yaw,
                                     color=(0.72, 0.74, 0.77), receptacle_class="sink"))
        b.receptacles.append(_surface("sink", "sink", c, s, yaw, inset=0.06))
    elif m.kind == "stove":
        c, s, yaw = _box_on_wall(wall, m.s, m.width, COUNTER_DEPTH, 0.0, COUNTER_HEIGHT)
        b.furniture.append(Furniture(name="stove", kind="stove", center=c, size=s, yaw=yaw,
                                     color=(0.16, 0.16, 0.17), receptacle_class="stove burner"))
        b.receptacles.append(_surface("stove_burner", "stove burner", c, s, yaw, inset=0.06))
    elif m.kind == "cabinet":
        _place_cabinet(b, wall, m, color)
    elif m.kind == "fridge":
        c, s, yaw = _box_on_wall(wall, m.s, m.width, 0.7, 0.0, 1.8)
        box = Container(name="fridge", kind="fridge", center=c, size=s, yaw=yaw, wall=0.05,
                        color=(0.93, 0.93, 0.95), door=Door(hinge=b.hinge(), max_angle=DOOR_MAX_ANGLE,
                                                            handle_z=0.2), shelves=(0.9,))
        b.containers.append(box)
        b.receptacles.append(_interior("fridge", box, 0.9))
    elif m.kind == "garbage_can":
        c, s, yaw = _box_on_wall(wall, m.s, 0.4, 0.4, 0.0, 0.6, depth0=0.03)
        b.furniture.append(Furniture(name="garbage_can", kind="garbage_can", center=c, size=s, yaw=yaw,
                                     color=(0.30, 0.36, 0.32), receptacle_class="garbage can"))
        b.receptacles.append(_surface("garbage_can", "garbage can", c, s, yaw, inset=0.03))
    else:
        raise ValueError(f"unknown module kind {m.kind!r}")


def _place_microwave(b: _Builder, wall: Wall, m: Module) -> None:
    """A microwave standing on a counter module, its door flush with the counter's front."""
    width, depth, height = 0.5, 0.35, 0.3
    slack = m.width - width - 0.1
    s = _cm(m.s + 0.05 + b.rng.uniform(0.0, max(slack, 0.0)))
    depth0 = COUNTER_DEPTH - 0.03 - depth
    c, size, yaw = _box_on_wall(wall, s, width, depth, COUNTER_HEIGHT, height, depth0=depth0)
    box = Container(name="microwave", kind="microwave", center=c, size=size, yaw=yaw, wall=0.02,
                    color=(0.22, 0.22, 0.24), door=Door(hinge="left", max_angle=DOOR_MAX_ANGLE, handle_z=0.0))
    b.containers.append(box)
    b.receptacles.append(_interior("microwave", box, box.wall))


def _place_cabinet(b: _Builder, wall: Wall, m: Module, color: tuple[float, float, float]) -> None:
    """An under-counter cabinet with one shelf; its top panel is the counter top."""
    c, s, yaw = _box_on_wall(wall, m.s, m.width, COUNTER_DEPTH, 0.0, COUNTER_HEIGHT)
    name = b.name("cabinet")
    shelf = 0.45
    box = Container(name=name, kind="cabinet", center=c, size=s, yaw=yaw, wall=0.02, color=color,
                    door=Door(hinge=b.hinge(), max_angle=DOOR_MAX_ANGLE, handle_z=0.3), shelves=(shelf,))
    b.containers.append(box)
    b.receptacles.append(_interior(name, box, shelf))


def _middle_modules(rng: np.random.Generator) -> list[Module]:
    """Sink, stove, microwave counter, 1–3 cabinets and 0–2 plain counters, shuffled."""
    mods = [Module("sink", 0.8), Module("stove", 0.6)]
    mods.append(Module("microwave_counter", _cm(rng.uniform(0.7, 1.0))))
    mods += [Module("cabinet", _cm(rng.choice([0.5, 0.6, 0.7]))) for _ in range(int(rng.integers(1, 4)))]
    mods += [Module("counter", _cm(rng.uniform(0.4, 1.0))) for _ in range(int(rng.integers(0, 3)))]
    order = rng.permutation(len(mods))
    return [mods[i] for i in order]


def _trim(mods: list[Module], length: float) -> list[Module]:
    """Drop optional modules (plain counters, then extra cabinets) until the run fits `length`."""
    mods = list(mods)
    while sum(m.width for m in mods) > length:
        plain = [m for m in mods if m.kind == "counter"]
        cabs = [m for m in mods if m.kind == "cabinet"]
        if plain:
            mods.remove(plain[-1])
        elif len(cabs) > 1:
            mods.remove(cabs[-1])
        else:
            raise _LayoutFailed("counter run too short")
    return mods


class _LayoutFailed(Exception):
    """A sampled layout violated a constraint; the generator draws another."""


def _lay_runs(b: _Builder, walls: list[Wall], k: int, two_runs: bool) -> list[tuple[Wall, list[Module]]]:
    """Choose the counter runs and place their modules along the walls."""
    rng = b.rng
    mid = _middle_modules(rng)
    fridge, can = Module("fridge", 0.7), Module("garbage_can", 0.4)
    if not two_runs:
        wall = walls[k]
        mods = [fridge, *_trim(mid, wall.length - 0.7 - 0.55 - 0.1), can]
        _pack(mods, wall.length, rng, gaps={len(mods) - 1})
        return [(wall, mods)]
    wa, wb = walls[k], walls[(k + 1) % 4]
    split = int(rng.integers(1, len(mid)))
    a_mods = [fridge, *mid[:split], Module("counter", 1.0)]
    b_mods = [Module("counter", _cm(rng.uniform(0.4, 0.8))), *mid[split:], can]
    _pack_to_end(a_mods, wa.length, rng)
    _pack(b_mods, wb.length - COUNTER_DEPTH, rng, gaps={len(b_mods) - 1}, start=COUNTER_DEPTH)
    return [(wa, a_mods), (wb, b_mods)]


def _pack(mods: list[Module], length: float, rng: np.random.Generator, gaps: Iterable[int] = (),
          start: float = 0.0) -> None:
    """Place modules contiguously from `start`, with random gaps before the indices in `gaps`."""
    gaps = set(gaps)
    total = sum(m.width for m in mods)
    slack = length - total - 0.05
    if slack < 0:
        raise _LayoutFailed("modules do not fit the wall")
    s = start + (0.05 if mods[0].kind == "fridge" else 0.0)
    for i, m in enumerate(mods):
        if i in gaps:
            s += _cm(rng.uniform(0.05, min(max(slack, 0.05), 0.6)))
        m.s = _cm(s)
        s = m.s + m.width
    if s > start + length + 1e-9:
        raise _LayoutFailed("modules overrun the wall")


def _pack_to_end(mods: list[Module], length: float, rng: np.random.Generator) -> None:
    """Place modules so the last one meets the wall's end (the corner), widening it to absorb slack."""
    total = sum(m.width for m in mods)
    slack = length - total - 0.05
    if slack < 0:
        raise _LayoutFailed("corner run too long")
    extra = _cm(min(slack, rng.uniform(0.0, 0.6)))
    start_gap = _cm(0.05 + slack - extra)
    mods[-1].width = _cm(length - start_gap - sum(m.width for m in mods[:-1]))
    s = start_gap
    for m in mods:
        m.s = _cm(s)
        s = m.s + m.width


# -------------------------------------------------------------------------------------- table, dock


def _run_margins(walls: list[Wall], runs: list[tuple[Wall, list[Module]]]) -> list[float]:
    """Distance to keep free from each wall (south, east, north, west) before the table."""
    used = {walls.index(w) for w, _ in runs}
    return [0.7 + CORRIDOR if i in used else CORRIDOR for i in range(4)]


def _place_table(b: _Builder, room: Room, margins: list[float]) -> None:
    """A table in the open area, with corridors all around it."""
    rng = b.rng
    length, width = _cm(rng.uniform(1.0, 1.4)), _cm(rng.uniform(0.7, 0.9))
    x0, x1 = margins[3], room.size_x - margins[1]
    y0, y1 = margins[0], room.size_y - margins[2]
    options = [(sx, sy, yaw) for sx, sy, yaw in ((length, width, 0.0), (width, length, math.pi / 2))
               if x1 - x0 >= sx and y1 - y0 >= sy]
    if not options:
        raise _LayoutFailed("no room for the table")
    ex, ey, yaw = options[int(rng.integers(len(options)))]
    cx = rng.uniform(x0 + ex / 2, x1 - ex / 2)
    cy = rng.uniform(y0 + ey / 2, y1 - ey / 2)
    # local size along the yawed axes: yaw 0 -> (length, width); yaw pi/2 -> same local size, rotated
    size = _v(length, width, TABLE_HEIGHT)
    center = _v(cx, cy, TABLE_HEIGHT / 2)
    b.furniture.append(Furniture(name="table", kind="table", center=center, size=size, yaw=yaw,
                                 color=(0.58, 0.42, 0.26), receptacle_class="table top"))
    b.receptacles.append(_surface("table_top", "table top", center, size, yaw, inset=0.05,
                                  clearance=0.4))


def _bodies(scene_parts: Iterable[Furniture | Container]) -> list[tuple[tuple, tuple, float]]:
    return [(p.center, p.size, p.yaw) for p in scene_parts]


def _choose_dock(b: _Builder, room: Room) -> Pose2D:
    """A free floor pose at least 0.6 m from furniture and 0.5 m from walls."""
    bodies = _bodies([*b.furniture, *b.containers])
    for _ in range(400):
        x = b.rng.uniform(0.5, room.size_x - 0.5)
        y = b.rng.uniform(0.5, room.size_y - 0.5)
        if all(point_box_distance((x, y), *body) >= 0.6 for body in bodies):
            return Pose2D(x=_r(x), y=_r(y), yaw=_r(b.rng.uniform(-math.pi, math.pi)))
    raise _LayoutFailed("no free dock pose")


# -------------------------------------------------------------------------------------- doors, checks


def _max_clear_angle(room: Room, c: Container, others: list[tuple[tuple, tuple, float]]) -> float:
    """The largest angle up to DOOR_MAX_ANGLE (0.05 rad steps) the door sweeps to without a hit."""
    best = 0.0
    for a in np.arange(0.05, DOOR_MAX_ANGLE + 1e-9, 0.05):
        if not door_clear(room, c, others, float(a)):
            break
        best = float(a)
    return best


def _fit_doors(b: _Builder, room: Room) -> None:
    """Pick each door's hinge side and opening limit so that it swings past 90° clear of everything."""
    fixed = _bodies(b.furniture)
    for i, c in enumerate(b.containers):
        others = fixed + _bodies(b.containers[:i] + b.containers[i + 1:])
        best: Container | None = None
        for hinge in (c.door.hinge, "right" if c.door.hinge == "left" else "left"):
            cand = c.model_copy(update={"door": c.door.model_copy(update={"hinge": hinge})})
            limit = _max_clear_angle(room, cand, others)
            if limit >= math.pi / 2:
                best = cand.model_copy(update={"door": cand.door.model_copy(update={"max_angle": _r(limit)})})
                break
        if best is None:
            raise _LayoutFailed(f"door of {c.name} cannot open")
        b.containers[i] = Container.model_validate(best.model_dump())


def _check_layout(scene: Scene) -> None:
    """Raise _LayoutFailed unless bodies are disjoint and every receptacle front is reachable."""
    bodies = _bodies([*scene.furniture, *scene.containers])
    for i in range(len(bodies)):
        for j in range(i + 1, len(bodies)):
            if boxes_overlap(bodies[i], bodies[j]):
                raise _LayoutFailed("bodies overlap")
    unreachable = [n for n, ok in reachable_fronts(scene).items() if not ok]
    if unreachable:
        raise _LayoutFailed(f"unreachable receptacles {unreachable}")


# -------------------------------------------------------------------------------------- generator


def _room(rng: np.random.Generator) -> Room:
    sx = round(rng.uniform(4.5, 6.0) / 0.05) * 0.05
    sy = round(rng.uniform(4.0, 5.5) / 0.05) * 0.05
    return Room(size_x=_r(sx), size_y=_r(sy), wall_height=WALL_HEIGHT, wall_thickness=WALL_THICKNESS)


def _attempt(rng: np.random.Generator, seed: int, name: str) -> Scene:
    """One try at a kitchen; raises _LayoutFailed when a constraint is violated."""
    room = _room(rng)
    walls = room_walls(room.size_x, room.size_y)
    b = _Builder(rng)
    runs = _lay_runs(b, walls, int(rng.integers(4)), bool(rng.random() < 0.6))
    color = _counter_color(rng)
    for wall, mods in runs:
        for m in mods:
            _place_module(b, wall, m, color)
    _place_table(b, room, _run_margins(walls, runs))
    _fit_doors(b, room)
    dock = _choose_dock(b, room)
    habits = sample_habits(rng, b.receptacles)
    scene = Scene(name=name, seed=seed, room=room, dock=dock, furniture=tuple(b.furniture),
                  containers=tuple(b.containers), receptacles=tuple(b.receptacles), habits=habits)
    _check_layout(scene)
    return scene


def generate_kitchen(seed: int, name: str) -> Scene:
    """A kitchen drawn deterministically from `seed`."""
    rng = np.random.default_rng(seed)
    last = ""
    for _ in range(MAX_ATTEMPTS):
        try:
            return _attempt(rng, seed, name)
        except _LayoutFailed as e:
            last = str(e)
    raise RuntimeError(f"no valid kitchen for seed {seed} after {MAX_ATTEMPTS} attempts ({last})")
