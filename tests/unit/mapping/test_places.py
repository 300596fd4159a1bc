"""Place evidence: the decayed recursion, a place left unseen keeping the prior's doubt, the miss probability."""

from __future__ import annotations

import numpy as np
import pytest

from services.mapping.messages import places_from_response, places_response
from services.mapping.places import (
    PRIOR_TASKS,
    PlaceEvidence,
    evidence_of,
    found_record,
    may_stop,
    miss_probability,
    mixed_presence,
    must_see,
)

RECEPTACLES = ("fridge", "sink", "cabinet_0")
SPOON = 2


def evidence(lam: float = 0.25) -> PlaceEvidence:
    return PlaceEvidence(RECEPTACLES, num_classes=4, lam=lam)


def test_the_recursion_is_the_decayed_sum_of_the_tasks() -> None:
    ev, lam = evidence(), 0.25
    tasks = [(["sink", "cabinet_0"], {"cabinet_0": [SPOON]}), (["cabinet_0"], {}),
             (["fridge", "cabinet_0"], {"cabinet_0": [SPOON, 3]})]
    for looked, found in tasks:
        ev.add(looked, found)
    w = (1 - lam) ** np.array([2.0, 1.0, 0.0])
    assert ev.looked == pytest.approx([w[2], w[0], w.sum()])
    assert ev.found[2, SPOON] == pytest.approx(w[0] + w[2]) and ev.found[2, 3] == pytest.approx(w[2])
    assert ev.n == 3


def test_a_place_never_looked_at_keeps_the_prior_and_one_often_seen_empty_loses_it() -> None:
    ev = evidence()
    for _ in range(20):  # every search ends at the cabinet, where the spoons are
        ev.add(["cabinet_0", "sink"], {"cabinet_0": [SPOON]})
    prior = np.full((3, 4), 0.2)
    p = ev.presence(prior)
    assert p[0, SPOON] == pytest.approx(0.2)  # the fridge: no evidence either way, the prior's doubt
    assert p[1, SPOON] < 0.05  # the sink: looked at often, never a spoon
    assert p[2, SPOON] == pytest.approx((1 / 0.25 + 0.2) / (1 / 0.25 + PRIOR_TASKS), rel=1e-3)
    # the evidence saturates at 1/λ tasks; the memorial map's uniform decay would have faded the fridge
    # towards 0, here only looking there can


def test_old_evidence_ages_back_towards_the_prior() -> None:
    ev = evidence(lam=0.5)
    ev.add(["sink"], {})
    empty_sink = ev.presence(np.full((3, 4), 0.3))[1, SPOON]
    for _ in range(6):
        ev.add(["cabinet_0"], {})
    assert empty_sink < ev.presence(np.full((3, 4), 0.3))[1, SPOON] < 0.3 + 1e-9
    assert ev.looked[1] == pytest.approx(0.5 ** 6)


def test_the_search_may_stop_once_the_places_left_unseen_are_unlikely() -> None:
    presence = np.zeros((3, 4))
    presence[:, SPOON] = [0.02, 0.1, 0.9]
    assert miss_probability(presence, SPOON, []) == 0.0
    assert miss_probability(presence, SPOON, [0, 1]) == pytest.approx(1 - 0.98 * 0.9)
    assert may_stop(presence, SPOON, [0], risk=0.05) and not may_stop(presence, SPOON, [0, 1], risk=0.05)


def test_malformed_evidence_and_updates_are_refused_with_the_reason() -> None:
    with pytest.raises(ValueError, match="repeat"):
        PlaceEvidence(("sink", "sink"), 4, 0.5)
    with pytest.raises(ValueError, match="0 < λ ≤ 1"):
        PlaceEvidence(RECEPTACLES, 4, 0.0)
    with pytest.raises(ValueError, match="found more often"):
        PlaceEvidence(RECEPTACLES, 4, 0.5, looked=np.zeros(3), found=np.ones((3, 4)))
    ev = evidence()
    with pytest.raises(ValueError, match="unknown receptacle 'oven'"):
        ev.add(["oven"], {})
    with pytest.raises(ValueError, match="did not look"):
        ev.add(["sink"], {"fridge": [SPOON]})
    with pytest.raises(ValueError, match="class id 9"):
        ev.add(["sink"], {"sink": [9]})
    with pytest.raises(ValueError, match="risk"):
        may_stop(np.zeros((3, 4)), SPOON, [0], risk=1.0)
    assert ev.n == 0 and not ev.looked.any()  # nothing half-folded in


def test_a_home_is_judged_by_other_homes_habits_only_while_its_evidence_fits_them() -> None:
    habits = np.full((3, 4), 0.02)
    habits[2, SPOON] = 0.9  # homes in general keep spoons in the cabinet
    anywhere = np.full((3, 4), 0.3)
    assert mixed_presence(evidence(), habits, anywhere)[1] == pytest.approx(0.5)  # no evidence: even odds
    tidy, messy = evidence(), evidence()
    for _ in range(6):
        tidy.add(list(RECEPTACLES), {"cabinet_0": [SPOON]})
        messy.add(list(RECEPTACLES), {"fridge": [SPOON, 3], "sink": [1]})
    presence, weight = mixed_presence(tidy, habits, anywhere)
    assert weight > 0.99 and presence[0, SPOON] < 0.01 and presence[2, SPOON] > 0.9  # each place its own rate
    presence, weight = mixed_presence(messy, habits, anywhere)
    looks = messy.looked.sum()  # the spoons found in the fridge, every task: one rate for every place
    assert weight < 0.01 and presence[:, SPOON] == pytest.approx((messy.looked[0] + 0.3) / (looks + 1), rel=0.02)
    assert presence[0, SPOON] == pytest.approx(presence[1, SPOON], rel=0.02)  # a chance find tells no place apart


def test_the_search_must_see_the_likely_places_before_the_rest_may_be_left() -> None:
    presence = {"cabinet_0": 0.9, "sink": 0.3, "fridge": 0.004, "microwave": 0.003}
    assert must_see(presence, 0.01) == {"cabinet_0", "sink"}  # the fridge and microwave: 0.7% together
    assert must_see(presence, 0.0) == set(presence)
    assert must_see({"fridge": 0.001}, 0.01) == set()


def test_a_task_record_is_checked_and_the_tasks_fold_in_order() -> None:
    record = found_record({"cabinet_0": [SPOON, SPOON], "sink": []}, RECEPTACLES, 4)
    assert record == {"cabinet_0": [SPOON], "sink": []}
    for bad, why in [([1], "must map"), ({"oven": []}, "unknown receptacles"), ({"sink": [0]}, "class ids"),
                     ({"sink": [4]}, "class ids"), ({"sink": [True]}, "class ids"), ({"sink": "2"}, "class ids"),
                     ({"sink": [1.5]}, "class ids"), ({"sink": list(range(1, 4)) * 2}, "at most")]:
        with pytest.raises(ValueError, match=why):
            found_record(bad, RECEPTACLES, 4)
    ev = evidence_of(RECEPTACLES, 4, 0.5, [record, None, {"fridge": [3]}])
    assert ev.n == 3  # a task without a record looked nowhere: it only ages the evidence
    assert ev.looked == pytest.approx([1.0, 0.25, 0.25]) and ev.found[2, SPOON] == pytest.approx(0.25)


def test_evidence_crosses_the_bus_whole_and_a_response_that_does_not_add_up_is_refused() -> None:
    ev = evidence_of(RECEPTACLES, 4, 0.25, [{"cabinet_0": [SPOON], "sink": [3]}, {"fridge": []}])
    back = places_from_response(places_response(ev), 0.25)
    assert back.receptacles == RECEPTACLES and back.n == 2
    assert back.looked == pytest.approx(ev.looked) and back.found == pytest.approx(ev.found)
    resp = places_response(ev)
    resp.found = resp.found[:-1]
    with pytest.raises(ValueError, match="does not match"):
        places_from_response(resp, 0.25)
    resp = places_response(ev)
    resp.looked[0] = float("nan")
    with pytest.raises(ValueError, match="finite"):
        places_from_response(resp, 0.25)
