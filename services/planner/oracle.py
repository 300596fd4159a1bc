"""The oracle agent: it knows the arrangement and looks only where the evidence for the answer is.

Its episode length is the floor no agent can go below with these primitives: existence "yes" visits
the nearest receptacle holding the object, counting visits every receptacle holding an instance,
containment "yes" opens the container that holds it; a "no" (or 0) needs no look at all.
"""

from __future__ import annotations

from services.planner.episode import EpisodeRunner
from services.planner.layout import Viewpoint
from services.planner.question import Question
from world.arrangement import Arrangement


class OracleRunner(EpisodeRunner):
    """EpisodeRunner whose targets are only the receptacles that hold the evidence."""

    arrangement: Arrangement

    def _targets(self, q: Question) -> list[Viewpoint]:
        holding = {o.receptacle for o in self.arrangement.objects if o.cls == q.object
                   and (q.type != "contains" or o.receptacle_kind == q.container)}
        return [vp for name, vp in self.layout.viewpoints.items() if name in holding]

    def _critical_region(self, q, memory, targets):
        return None
