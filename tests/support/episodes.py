"""Fixed arrangements of the default home for question-answering tests."""

from __future__ import annotations

from world.arrangement import Arrangement, ObjectInstance
from world.scene import DEFAULT_SCENE, Scene, load_scene


def place(scene: Scene, cls: str, instance: int, receptacle: str, dx: float = 0.0, dy: float = 0.0) -> ObjectInstance:
    """An object standing at a receptacle region's center (shifted along the map axes)."""
    rec = scene.receptacle(receptacle)
    return ObjectInstance(cls=cls, instance=instance, receptacle=receptacle, receptacle_kind=rec.kind,
                          x=rec.center[0] + dx, y=rec.center[1] + dy, z=rec.bottom, yaw=0.0)


def fixed_arrangement(scene: Scene) -> Arrangement:
    """An apple and two spoons on the table, a mug in the microwave, a bowl in the sink."""
    objects = (
        place(scene, "apple", 0, "table_top", -0.3, 0.0),
        place(scene, "spoon", 0, "table_top", 0.15, 0.1),
        place(scene, "spoon", 1, "table_top", 0.35, -0.15),
        place(scene, "mug", 0, "microwave"),
        place(scene, "bowl", 0, "sink"),
    )
    return Arrangement(scene_name=scene.name, seed=-1, objects=objects)


def local_episode(question: str):
    """The question on the fast path in the fixed arrangement, oracle eyes, no memory: what the distributed stack
    answers on its first task, episode for episode."""
    from iqa.evaluation.localstack import LocalStack
    from services.perception.detector import OracleDetector
    from services.planner.episode import EpisodeRunner
    from services.planner.question import parse_question
    from services.planner.settings import PlannerCoreSettings

    scene = load_scene(DEFAULT_SCENE)
    local = LocalStack(scene, detector=OracleDetector())
    local.load(fixed_arrangement(scene))
    return EpisodeRunner(local.layout, local, PlannerCoreSettings()).run(parse_question(question), question, "local")
