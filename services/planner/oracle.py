"""Reference agents. The oracle floor knows the arrangement and looks only where the evidence for the answer is:
its episode length is the floor no agent can go below with these primitives (existence "yes" visits the nearest
receptacle holding the object, counting visits every receptacle holding an instance, containment "yes" opens the
container that holds it; a "no" (or 0) needs no look at all). The habits ceiling knows how likely each
receptacle is to hold each class (the home's habits, not the arrangement) and searches and stops by the evidence
rule with that knowledge: no memory can know more of where things are.
"""

from __future__ import annotations

import numpy as np

from services.planner.episode import EpisodeRunner
from services.planner.layout import Viewpoint
from services.planner.question import Question
from world.arrangement import Arrangement
from world.vocabulary import class_id


class OracleRunner(EpisodeRunner):
    """EpisodeRunner whose targets are only the receptacles that hold the evidence."""

    arrangement: Arrangement

    def _targets(self, q: Question) -> list[Viewpoint]:
        holding = {o.receptacle for o in self.arrangement.objects if o.cls == q.object
                   and (q.type != "contains" or o.receptacle_kind == q.container)}
        return [vp for name, vp in self.layout.viewpoints.items() if name in holding]

    def _critical_region(self, q, memory, targets):
        return None


class HabitsRunner(EpisodeRunner):
    """EpisodeRunner whose place presence is given, not learned: `presence` (R, C) over the layout's receptacles,
    the chance each holds a class in a task. It steers the search and ends it by the evidence rule
    (`stop_risk`) from the first task on."""

    presence: np.ndarray

    def _place_presence(self, q: Question, targets: list[Viewpoint]) -> dict[str, float] | None:
        rows = {r.name: i for i, r in enumerate(self.layout.scene.receptacles)}
        return {vp.receptacle: float(self.presence[rows[vp.receptacle], class_id(q.object)]) for vp in targets}
