"""The place prior: fit on the training homes only, and read back strictly."""

from __future__ import annotations

import json

import pytest

from iqa.evaluation.dataset import generate_dataset
from iqa.training.place_prior import fit_place_prior
from services.planner.place_prior import DEFAULT_PLACE_PRIOR, PlacePriorError, load_place_prior
from world.vocabulary import CLASS_NAMES, class_id


def test_the_prior_is_fit_on_the_training_homes_and_not_the_test_homes() -> None:
    one = fit_place_prior(generate_dataset(0, train_homes=2, test_homes=1, tasks_per_home=4))
    other = fit_place_prior(generate_dataset(0, train_homes=2, test_homes=2, tasks_per_home=4))
    assert one.kinds == other.kinds and one.anywhere == other.anywhere  # more test homes change nothing
    assert one.source["homes"] == 2 and one.source["tasks"] == 8
    assert all(0.0 <= v <= 1.0 for rates in one.kinds.values() for v in rates.values())


def test_the_shipped_prior_reads_back_and_gives_tables_per_receptacle() -> None:
    prior = load_place_prior()
    habits, anywhere = prior.tables(["sink", "fridge", "no such kind"])
    spoon = class_id("spoon")
    assert habits[0, spoon] > habits[1, spoon] and habits[2, spoon] == 0.0  # spoons go to sinks, not fridges
    assert anywhere[0, spoon] == anywhere[1, spoon] == prior.anywhere["spoon"] > 0.0


@pytest.mark.parametrize(("text", "reason"), [
    ("{", "unreadable"),
    ('{"format": "other", "kinds": {}, "anywhere": {}}', "not a place prior"),
    ('{"kinds": {"dragon": {}}, "anywhere": {}}', "unknown object classes"),
    ('{"kinds": {"spoon": {"sink": 1.5}}, "anywhere": {}}', "must lie in [0, 1]"),
])
def test_a_malformed_prior_file_is_refused_with_the_reason(tmp_path, text: str, reason: str) -> None:
    path = tmp_path / "prior.json"
    path.write_text(text)
    with pytest.raises(PlacePriorError, match=reason.replace("[", r"\[").replace("]", r"\]")):
        load_place_prior(path)
    with pytest.raises(PlacePriorError, match="iqa train place-prior"):
        load_place_prior(tmp_path / "missing.json")
    assert json.loads(DEFAULT_PLACE_PRIOR.read_text())["format"] == "memorial-iqa/place-prior"


class Remembers:
    """An executor that only remembers: the place evidence of ten tasks that found spoons at the sink and nothing
    anywhere else they looked, which was everywhere but the fridge."""

    def __init__(self, names: tuple[str, ...]) -> None:
        from services.mapping.places import evidence_of

        record = {n: [class_id("spoon")] if n == "sink" else [] for n in names if n != "fridge"}
        self.evidence = evidence_of(names, len(CLASS_NAMES), 0.05, [record] * 10)

    def places(self):
        return self.evidence


def test_without_the_habits_of_other_homes_a_place_never_looked_at_keeps_the_rate_of_anywhere(scene) -> None:
    from services.planner.episode import EpisodeRunner
    from services.planner.layout import HomeLayout
    from services.planner.question import parse_question
    from services.planner.settings import PlannerCoreSettings

    layout = HomeLayout(scene)
    executor = Remembers(tuple(r.name for r in scene.receptacles))
    question = parse_question("How many spoons are there in the room?")
    targets = list(layout.viewpoints.values())
    fridge = "fridge"
    presence = {}
    for habits in (True, False):
        settings = PlannerCoreSettings(use_memory=True, early_stop_rule="evidence", place_habits=habits)
        presence[habits] = EpisodeRunner(layout, executor, settings)._place_presence(question, targets)
    assert presence[True]["sink"] > 0.9 and presence[False]["sink"] > 0.9  # the home's own evidence
    assert presence[False][fridge] == pytest.approx(load_place_prior().anywhere["spoon"])  # never looked at
    assert presence[True][fridge] < 1e-3  # the home keeps to habits, and other homes keep no spoons in a fridge
