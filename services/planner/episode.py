"""One episode: a question, primitives executed one at a time in lockstep, an answer from evidence.

The planner decides the next primitive only after mapping has integrated everything up to the end
of the previous one (the executor's barrier), so an episode is the same whether the services run as
separate processes or in one.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, field
from functools import cache
from pathlib import Path
from typing import Protocol

import numpy as np

from bus.motion import Motion
from services.mapping.memory import critical_region, observed_share, region_agreement
from services.mapping.places import PlaceEvidence, miss_chance, mixed_presence, must_see
from services.planner.evidence import Observation, Recollection, stands_in
from services.planner.layout import HomeLayout, Viewpoint
from services.planner.navigator import NoPath, plan_path, traversable
from services.planner.place_prior import PlacePrior, load_place_prior
from services.planner.question import Question
from services.planner.search_order import Place, Search, next_place, optimal_next_place, straight
from services.planner.settings import PlannerCoreSettings
from services.planner.steps import MAX_STEPS, navigation_steps
from world.grid import GridSpec
from world.scene import Receptacle
from world.vocabulary import class_id

log = logging.getLogger(__name__)
OPEN_ENOUGH = 0.6  # rad: a door open primitive that failed but left the door this wide still opened it
BLOCKING_DETOUR = 1.0  # m: a door left open that lengthens the way on by more than this is closed first
SETTLE_SECONDS = 0.3  # sim time an executor's begin() runs so that the first scans and frames exist


@cache
def place_prior(path: Path) -> PlacePrior:
    """The place prior of a file, read once."""
    return load_place_prior(path)


class Executor(Protocol):
    """Runs primitives on the robot (through the bus or in process) and reports the maps."""

    def begin(self, task_id: str) -> float: ...
    def base_pose(self) -> tuple[float, float, float]: ...
    def occupancy(self) -> tuple[object, np.ndarray]: ...
    def navigate(self, waypoints: list[tuple[float, float, float]]) -> Motion: ...
    def arm(self, primitive: str, container: str = "", max_angle: float = 0.0) -> Motion: ...
    def observe(self) -> Observation: ...
    def memorial(self) -> Recollection | None: ...
    def places(self) -> PlaceEvidence | None: ...
    def approach_pose(self, container: str) -> tuple[float, float, float] | None: ...


@dataclass
class EpisodeResult:
    """The answer and what it cost."""

    question: str
    type: str
    object: str
    container: str | None
    answer: str
    steps: int
    path_length: float
    sim_time: float
    early_stop: bool
    visited: list[str] = field(default_factory=list)
    primitives: list[str] = field(default_factory=list)
    capped: bool = False
    looked: list[str] = field(default_factory=list)  # receptacles seen (scanned; into, if it has a door)

    def to_json(self) -> dict:
        """A JSON-able record."""
        return asdict(self)


class EpisodeRunner:
    """The default policy: deterministic semantic search with early stop (DESIGN section 6)."""

    def __init__(self, layout: HomeLayout, executor: Executor, settings: PlannerCoreSettings) -> None:
        self.layout, self.x, self.settings = layout, executor, settings
        self._spread: dict[int, float | None] = {}  # per class: the share of receptacles its region lies in
        self.left_open: tuple[str, tuple[float, float, float]] | None = None  # the last door opened, where from

    # ------------------------------------------------------------------ the episode

    def run(self, question: Question, text: str, task_id: str) -> EpisodeResult:
        """Explore until the evidence settles the question, early stop fires, or the step cap."""
        start = self.x.begin(task_id)
        self._spread = {}
        self.steps, self.path, self.t_end = 0, 0.0, start
        self.primitives: list[str] = []
        recalled = self.x.memorial() if self.settings.use_memory else None
        memory = recalled.probs if recalled is not None else None
        targets = self._targets(question)
        obs = self.x.observe()
        # a class the memory finds almost anywhere: no early stop, and its memory says nothing of where to look
        habitless = self._habitless(question, targets, self._class_holders(question, recalled, targets, obs.spec))
        region = None if habitless else self._critical_region(question, recalled, targets)
        steer = None if habitless else memory
        holders = self._region_holders(targets, region, obs.spec)
        theta = self._stop_share(question)
        region_receptacles = self._region_receptacles(holders, region)
        presence = self._place_presence(question, targets)
        if presence is not None:  # place evidence ends the search and steers it instead of the critical region
            region, steer = None, None
            region_receptacles = must_see(presence, self.settings.stop_risk) if self._may_stop_early(question) \
                else set()
        self.left_open = None
        self.door_angles: dict[str, float] = {}  # the angle each door this task opened was left at
        visited: list[str] = []
        looked: set[str] = set()  # receptacles the camera saw into (doors opened)
        early = False
        while True:
            if self._settled(question, obs, visited, targets) or self.steps >= self.settings.max_steps:
                break
            if presence is not None and self._may_stop_early(question) and self._rest_unlikely(presence, looked):
                early = True
                break
            trust = self._memory_trust(memory, obs)
            if region is not None and region.any() and trust == "trusted" \
                    and observed_share(region, self._region_view(obs, looked)) >= theta:
                early = True
                break
            # the search heads for the region's receptacles unless the memory is already seen to be wrong
            ends = region_receptacles if trust != "distrusted" else set()
            nxt = self._choose(question, targets, visited, steer, ends, presence)
            if nxt is None:
                break
            visited.append(nxt.receptacle)
            if self._visit(nxt):
                looked.add(nxt.receptacle)
            obs = self.x.observe()
            if (near := self._look_pose(question, nxt, looked, obs)) is not None:
                self._look(nxt, near)
                obs = self.x.observe()
        answer = self._answer(question, obs)
        self._count("answer", 1)
        result = EpisodeResult(text, question.type, question.object, question.container, answer,
                               min(self.steps, MAX_STEPS), round(self.path, 3), round(self.t_end - start, 3), early,
                               visited, self.primitives, self.steps >= self.settings.max_steps,
                               [vp.receptacle for vp in targets if vp.receptacle in looked])
        log.info("episode %s: %s -> %s in %d steps (early stop %s)", task_id, text, answer, result.steps, early)
        log.info("episode %s evidence: %s", task_id, self._evidence_summary(question, obs))
        return result

    def _evidence_summary(self, q: Question, obs: Observation) -> str:
        """The confirmed tracks the answer rests on, one short text (for the log)."""
        classes = [q.object] + ([q.container] if q.container else [])
        parts = []
        for name in classes:
            cid = class_id(name)
            for t in obs.tracks:
                if t.cls_id == cid:
                    parts.append(f"{name} at ({t.position[0]:.2f}, {t.position[1]:.2f}, {t.position[2]:.2f}) "
                                 f"obs {t.observations} score {t.score:.2f} inner {t.inner_points}")
        return "; ".join(parts) or "no track of " + " or ".join(classes)

    def _may_stop_early(self, q: Question) -> bool:
        """Whether place evidence may end this search early: a count, or an existence question (its "no"),
        with early stop on; a containment question sees every receptacle of its kind."""
        return self.settings.early_stop and q.type in ("counting", "existence")

    def _rest_unlikely(self, presence: dict[str, float], looked: set[str]) -> bool:
        """Whether the target receptacles not yet seen hold the class with a chance within stop_risk."""
        return miss_chance(p for name, p in presence.items() if name not in looked) <= self.settings.stop_risk

    def _place_presence(self, q: Question, targets: list[Viewpoint]) -> dict[str, float] | None:
        """With early_stop_rule=evidence and memory: per target receptacle, the chance it holds the question's
        class in this task (place evidence under the prior of homes in general mixed with "anywhere", by how
        well each explains this home's evidence; docs/maps.md); else None."""
        if self.settings.early_stop_rule != "evidence" or not self.settings.use_memory:
            return None
        evidence = self.x.places()
        if evidence is None:
            log.warning("early_stop_rule evidence: this executor keeps no place evidence; the search runs to the "
                        "end")
            return None
        kinds = [self.layout.scene.receptacle(name).kind for name in evidence.receptacles]
        habits, anywhere = place_prior(self.settings.place_prior).tables(kinds)
        presence, weight = mixed_presence(evidence, habits, anywhere) if self.settings.place_habits \
            else (evidence.presence(anywhere), 0.0)
        p = presence[:, class_id(q.object)]
        rows = {name: i for i, name in enumerate(evidence.receptacles)}
        log.info("place evidence of %d tasks (habits of other homes weigh %.2f): %s", evidence.n, weight,
                 ", ".join(f"{vp.receptacle} {p[rows[vp.receptacle]]:.3f}" for vp in targets))
        return {vp.receptacle: float(p[rows[vp.receptacle]]) for vp in targets}

    def _targets(self, q: Question) -> list[Viewpoint]:
        """Receptacles that could settle the question: the container's (contains) or all of them."""
        vps = self.layout.viewpoints
        if q.type == "contains":
            return [vps[n] for n in self.layout.receptacles_of(q.container) if n in vps]
        return list(vps.values())

    def _critical_region(self, q: Question, recalled: Recollection | None, targets: list[Viewpoint]
                         ) -> np.ndarray | None:
        """Eq. 3.4's region for the target (restricted to the container for contains), or None: no early stop
        without memory, while the memory folds in fewer than `early_stop_min_tasks` tasks, or for counting
        unless `early_stop_counting`."""
        if recalled is None or not self.settings.early_stop or recalled.tasks < self.settings.early_stop_min_tasks:
            return None
        if q.type == "counting" and not self.settings.early_stop_counting:
            return None
        region = critical_region(recalled.probs, class_id(q.object), self.settings.decay_lambda, self.settings.k)
        if q.type == "contains":
            spec = self.x.observe().spec
            inside = np.zeros_like(region)
            for vp in targets:
                inside |= self.layout.receptacle_cells(vp.receptacle, spec)
            region &= inside
        return region

    def _class_holders(self, q: Question, recalled: Recollection | None, targets: list[Viewpoint],
                       spec: GridSpec) -> dict[str, np.ndarray]:
        """The receptacles holding the critical region of a count's or an existence question's class, whether
        or not early stop may fire (none for containment, without memory, or while it folds in fewer than
        `early_stop_min_tasks` tasks: a class seen in one arrangement at five places has no habits yet shown
        either way)."""
        if recalled is None or q.type == "contains" or recalled.tasks < self.settings.early_stop_min_tasks:
            return {}
        region = critical_region(recalled.probs, class_id(q.object), self.settings.decay_lambda, self.settings.k)
        return self._region_holders(targets, region, spec)

    def _habitless(self, q: Question, targets: list[Viewpoint], holders: dict[str, np.ndarray]) -> bool:
        """Whether the critical region of a count or an existence question spreads over more than
        `count_region_share` or `existence_region_share` of the receptacles: the memory has found the class
        almost anywhere, so the few receptacles left unseen are as likely to hold an instance as the ones
        seen (a search that stopped early would miss it), and its memory is no guide to where to look first
        (on the static split, a search steered by it went back and forth: 162 steps where the nearest tour
        took 146). A containment question's region lies in the receptacles of one kind, which it must all see."""
        share = {"counting": self.settings.count_region_share,
                 "existence": self.settings.existence_region_share}.get(q.type)
        return share is not None and len(holders) > share * len(targets)

    def _stop_share(self, q: Question) -> float:
        """The share of the critical region that must be seen for early stop: all of it for a count by
        default (`count_theta`), as one instance in the share left unseen loses the count."""
        return self.settings.count_theta if q.type == "counting" else self.settings.theta

    def _memory_trust(self, memory: np.ndarray | None, obs: Observation) -> str:
        """What the objects seen so far this task say of the memory: "trusted" (enough of them stand where
        its critical regions put their classes: early stop may end the search), "distrusted" (too few do:
        the home's things moved, search on) or "unknown" (too few judged yet: a region seen from the dock
        before anything was looked at is no evidence). Without memory, or with trust_share 0, "trusted"."""
        if memory is None or self.settings.trust_share <= 0.0:
            return "trusted"
        tracks = [t for t in obs.tracks if not t.is_receptacle]
        if not tracks:
            return "unknown"
        rows, cols, _ = obs.spec.cells_of(np.array([t.position[:2] for t in tracks]))
        agree, judged = region_agreement(memory, [t.cls_id for t in tracks], rows.tolist(), cols.tolist(),
                                         self.settings.decay_lambda, self.settings.k)
        if judged < self.settings.trust_min_objects:
            return "unknown"
        share, chance = agree / judged, self._chance_agreement(memory, [t.cls_id for t in tracks], obs.spec)
        beyond = (share - chance) / (1.0 - chance) if chance < 1.0 else 0.0
        log.debug("memory agreement: %d of %d objects seen lie in their class's critical region (by chance %.2f)",
                  agree, judged, chance)
        lift = self.settings.trust_beyond_chance
        return "trusted" if share >= self.settings.trust_share and (lift <= 0.0 or beyond >= lift) else "distrusted"

    def _chance_agreement(self, memory: np.ndarray, cls_ids: list[int], spec: GridSpec) -> float:
        """The share of the judged objects expected to agree with the memory if the things were placed
        without regard to it: per object, the share of receptacles that hold its class's critical region."""
        names = list(self.layout.viewpoints)
        shares = []
        for cls in cls_ids:
            if cls not in self._spread:
                region = critical_region(memory, cls, self.settings.decay_lambda, self.settings.k)
                held = self.layout.region_holders(region, names, spec, self.settings.region_margin)
                self._spread[cls] = len(held) / len(names) if region.any() and names else None
            if self._spread[cls] is not None:
                shares.append(self._spread[cls])
        return float(np.mean(shares)) if shares else 0.0

    def _region_view(self, obs: Observation, looked: set[str]) -> np.ndarray:
        """The cells that count as observed for early stop: those seen this task, less (unless
        `region_seen_from_afar`) the cells of receptacles not yet looked into — a fridge's cells are in
        view from across the room, its shelves are not."""
        if self.settings.region_seen_from_afar:
            return obs.coverage
        seen = obs.coverage.copy()
        for name in self.layout.viewpoints:
            if name not in looked:
                seen &= ~self.layout.receptacle_cells(name, obs.spec)
        return seen

    def _settled(self, q: Question, obs: Observation, visited: list[str], targets: list[Viewpoint]) -> bool:
        """Whether this task's evidence answers the question already."""
        return self._found(q, obs) or len(visited) >= len(targets)

    def _found(self, q: Question, obs: Observation) -> bool:
        """Whether the evidence gives the answer that no further look could change: a "yes", or the largest
        count."""
        obj = class_id(q.object)
        if q.type == "existence":
            return obs.count(obj) >= 1
        if q.type == "counting":
            return obs.count(obj) >= self.settings.max_count
        return obs.contained_in(obj, self._regions(q))

    def _answer(self, q: Question, obs: Observation) -> str:
        obj = class_id(q.object)
        if q.type == "existence":
            return "yes" if obs.count(obj) >= 1 else "no"
        if q.type == "counting":
            return str(min(obs.count(obj), self.settings.max_count))
        return "yes" if obs.contained_in(obj, self._regions(q)) else "no"

    def _regions(self, q: Question) -> list[Receptacle]:
        """The layout's receptacles of the question's container kind."""
        return [self.layout.scene.receptacle(n) for n in self.layout.receptacles_of(q.container or "")]

    # ------------------------------------------------------------------ choosing where to look

    def _prior(self, vp: Viewpoint, memory: np.ndarray | None, obj: int, spec: GridSpec) -> float:
        """How likely the target is at a receptacle: memory there (if any) plus a small uniform share."""
        base = 1.0 / max(len(self.layout.viewpoints), 1)
        if memory is None:
            return base
        cells = self.layout.receptacle_cells(vp.receptacle, spec)
        return float(memory[..., obj][cells].max(initial=0.0)) + self.settings.exploration * base

    def _region_holders(self, targets: list[Viewpoint], region: np.ndarray | None, spec: GridSpec
                        ) -> dict[str, np.ndarray]:
        """The cells of the critical region each target receptacle holds (`HomeLayout.region_holders`)."""
        if region is None:
            return {}
        return self.layout.region_holders(region, [vp.receptacle for vp in targets], spec, self.settings.region_margin)

    def _region_receptacles(self, holders: dict[str, np.ndarray], region: np.ndarray | None) -> set[str]:
        """The receptacles that hold the critical region, if together they hold enough of it for early stop
        to fire once they are all seen (else none: seeing them does not predict the stop)."""
        if region is None or not holders:
            return set()
        held = np.zeros_like(region)
        for cells in holders.values():
            held |= cells
        return set(holders) if held.sum() >= self.settings.theta * region.sum() else set()

    def _choose(self, q: Question, targets: list[Viewpoint], visited: list[str], memory: np.ndarray | None,
                region_receptacles: set[str], presence: dict[str, float] | None = None) -> Viewpoint | None:
        """The unvisited receptacle that makes the expected steps until the search ends least
        (`search_order`): the target may be found there (existence, containment: with the probability
        that it is in the room at all, shared by the prior) or early stop may fire."""
        spec = self.x.observe().spec
        finds = q.type in ("existence", "contains")
        present = self.settings.presence_prior if finds else 0.0
        base = self.settings.exploration / max(len(self.layout.viewpoints), 1)
        priors = ({vp.receptacle: (presence[vp.receptacle] + base if presence is not None
                                   else self._prior(vp, memory, class_id(q.object), spec)) for vp in targets}
                  if finds else {})
        total = sum(priors.values())
        places, by_name = [], {}
        for vp in targets:
            if vp.receptacle in visited:
                continue
            mass = present * priors[vp.receptacle] / total if finds and total > 0 else 0.0
            regrasp = bool(vp.container) and self.layout.widen_pose(vp.container) is not None
            places.append(Place(vp.receptacle, vp.pose[0], vp.pose[1], vp.openable, mass, regrasp))
            by_name[vp.receptacle] = vp
        x, y, _ = self.x.base_pose()
        choose = optimal_next_place if self.settings.search_order == "exact" else next_place
        way = self.layout.way_to if self.settings.route_distances else straight
        best = choose(x, y, places, Search(1.0 - present, frozenset(region_receptacles)), way)
        return None if best is None else by_name[best.name]

    # ------------------------------------------------------------------ primitives

    def _count(self, name: str, steps: int) -> None:
        self.steps += steps
        self.primitives.append(name)

    def _navigate(self, goal: tuple[float, float, float]) -> bool:
        """Drive to a pose along an A* path on the live occupancy grid; replan once if blocked."""
        for attempt in range(2):
            spec, occupied = self.x.occupancy()
            free = traversable(occupied, spec.resolution, self.layout.clearance - 0.05)
            try:
                path = plan_path(spec, free, self.x.base_pose(), goal)
            except NoPath as exc:
                log.warning("no path to %s: %s", goal, exc)
                return False
            m = self.x.navigate(path)
            self.path += m.distance
            self.t_end = max(self.t_end, m.end_time)
            self._count(f"navigate({goal[0]:.2f},{goal[1]:.2f})", navigation_steps(m.distance, m.turned))
            if m.success:
                return True
            log.warning("navigation attempt %d failed: %s", attempt + 1, m.message)
        return False

    def _arm(self, primitive: str, container: str = "") -> bool:
        return self._arm_motion(primitive, container).success

    def _arm_motion(self, primitive: str, container: str = "", max_angle: float = 0.0) -> Motion:
        m = self.x.arm(primitive, container, max_angle)
        self.t_end = max(self.t_end, m.end_time)
        self._count(f"{primitive}({container})" if container else primitive, 1)
        if not m.success:
            log.warning("%s %s failed: %s", primitive, container, m.message)
        return m

    def _open(self, container: str, max_angle: float = 0.0) -> bool:
        """Open a door (no wider than `max_angle` if positive); whether it stands open enough to look in (an
        opening that stopped short of its goal, e.g. the held arm lagging near its reach, may still have left
        it wide)."""
        m = self._arm_motion("open", container, max_angle)
        if m.door_angle > 0.0:
            self.door_angles[container] = m.door_angle
        return m.success or m.door_angle >= OPEN_ENOUGH

    def _visit(self, vp: Viewpoint) -> bool:
        """Go and look: drive there (to the fallback viewpoint if another door left open blocks the way),
        open the door if it has one (wider from a second pose if the first leaves the leaf across the
        opening), look, tuck the arm, close the door.
        Whether the camera saw into the receptacle (reached the viewpoint, its door, if any, open)."""
        opened = tried = False
        approach = self.x.approach_pose(vp.container) if vp.openable and vp.container else None
        if vp.openable and approach is None:
            log.warning("the %s door cannot be opened from any base pose; looking from outside", vp.container)
        self._close_if_in_the_way(approach or vp.pose)
        if approach is not None and self._navigate(approach):
            tried = True
            opened = self._open(vp.container, self.layout.first_opening(vp.container))
        at_door = approach
        widen = self.layout.widen_pose(vp.container) if opened and vp.container else None
        if widen is not None and self._leave(vp.container, at_door) and self._navigate(widen):
            at_door = widen
            self._open(vp.container)  # a failed re-grasp leaves the door as the first opening did
        if tried:  # where turning would sweep the tucked hand through the open leaf, back off straight first
            self._leave(vp.container, at_door)
        if not self._navigate(vp.pose) and (vp.fallback is None or not self._navigate(vp.fallback)):
            return False
        scanned = self._arm(f"scan_{vp.scan}")
        self._arm("tuck")  # drive with the arm folded: at home the hand sweeps 0.75 m ahead at counter height
        if opened and self.settings.close_doors:
            self._close(vp.container, at_door)
        elif opened:
            self.left_open = (vp.container, at_door)
        return scanned and (opened or not vp.openable)

    def _look_pose(self, q: Question, vp: Viewpoint, looked: set[str], obs: Observation
                   ) -> tuple[float, float, float] | None:
        """Where to look closer at a receptacle just scanned, if worth it: for small instances of the question's
        class, or any class in the container a containment question names, before its "no" (a container's
        only while its door stands open after the look inside, at the angle it was left); with look_when=unsure
        only where the map (`obs`, after the scan) is unsure."""
        s = self.settings
        if not (s.look_closer and (q.object in s.look_classes or q.type == "contains")):
            return None
        if not vp.openable:
            pose = self.layout.look_pose(vp.receptacle)
        elif vp.receptacle in looked and self.left_open is not None and self.left_open[0] == vp.container \
                and vp.container in self.door_angles:
            pose = self.layout.look_pose(vp.receptacle, ((vp.container, self.door_angles[vp.container]),))
        else:
            return None
        if pose is None:
            return None
        if self._found(q, obs) or (s.look_when == "unsure" and not self._unsure_at(q, vp, obs)):
            return None
        return pose

    def _unsure_at(self, q: Question, vp: Viewpoint, obs: Observation) -> bool:
        """Whether the map is unsure of a receptacle's small things after its scan: the question's class was
        detected over it (a track seen in too few frames, or one that may hide a neighbour), or other objects
        stand on or in it that may hide the class. A bare surface or an empty shelf is not looked at again."""
        cells = self.layout.receptacle_cells(vp.receptacle, obs.spec)
        if float(obs.probs[..., class_id(q.object)][cells].max(initial=0.0)) >= self.settings.look_min_prob:
            return True
        rec = self.layout.scene.receptacle(vp.receptacle)
        return any(not t.is_receptacle and stands_in(t, rec, obs.containment_margin) for t in obs.tracks)

    def _look(self, vp: Viewpoint, pose: tuple[float, float, float]) -> bool:
        """Drive up to a surface or an open container, bring the camera close to it, and tuck the arm again."""
        if not vp.openable:
            self._close_if_in_the_way(pose)
        if not self._navigate(pose):
            return False
        looked = self._arm("look", vp.receptacle)
        self._arm("tuck")
        return looked

    def _close_if_in_the_way(self, goal: tuple[float, float, float]) -> None:
        """Close the door last looked behind, before driving to `goal`, if its open leaf lengthens the way
        there by more than BLOCKING_DETOUR (with `close_blocking_doors`); doors opened earlier stay open."""
        if self.left_open is None or not self.settings.close_blocking_doors:
            return
        container, at_door = self.left_open
        self.left_open = None
        here = self.x.base_pose()
        detour = self.layout.detour_by_leaf(here[:2], goal[:2], container)
        if detour > BLOCKING_DETOUR:
            log.info("closing %s: left open, it adds %.1f m to the way on", container, detour)
            self._close(container, at_door)

    def _close(self, container: str, at_door: tuple[float, float, float] | None) -> None:
        """Go back to where the door was opened from and close it."""
        if self._leave(container, at_door) and at_door is not None and self._navigate(at_door):
            self._arm("close", container)

    def _leave(self, container: str, pose: tuple[float, float, float] | None) -> bool:
        """Back off straight from a pose at an open door where turning there would sweep the leaf."""
        leave = self.layout.leave_pose(container, pose)
        return leave is None or self._navigate(leave)
