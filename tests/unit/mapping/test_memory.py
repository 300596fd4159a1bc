"""Memorial map math: recursion vs eq. 3.2, conventions (λ = 1, n = 0, λ → 0), decay modes, eq. 3.4."""

from __future__ import annotations

import numpy as np
import pytest

from services.mapping.memory import (
    MemorialMap,
    closed_form,
    critical_region,
    early_stop,
    observed_share,
    prior_channel,
    region_agreement,
    thesis_initial_map,
)

SHAPE = (6, 5, 4)


def random_maps(n: int, seed: int = 0) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """n random task maps (float32) and coverages (bool)."""
    rng = np.random.default_rng(seed)
    maps = [rng.random(SHAPE, dtype=np.float32) for _ in range(n)]
    covs = [rng.random(SHAPE[:2]) < 0.6 for _ in range(n)]
    return maps, covs


def fold(maps: list[np.ndarray], lam: float, decay: str = "uniform", covs: list | None = None) -> MemorialMap:
    """A MemorialMap with the maps added in order."""
    mem = MemorialMap.empty(SHAPE, lam, decay)  # type: ignore[arg-type]
    for i, m in enumerate(maps):
        mem.add(m, None if covs is None else covs[i])
    return mem


@pytest.mark.parametrize("lam", [0.25, 0.5, 0.75, 0.9])
def test_recursion_equals_closed_form(lam: float) -> None:
    maps, _ = random_maps(20, seed=int(lam * 100))
    mem = MemorialMap.empty(SHAPE, lam)
    for n in range(1, 21):
        mem.add(maps[n - 1])
        assert mem.n == n
        np.testing.assert_allclose(mem.value(), closed_form(maps[:n], lam), atol=1e-6)


def test_closed_form_matches_thesis_normalisation() -> None:
    maps, _ = random_maps(7)
    lam, n = 0.3, 7
    # eq. 3.2's second form: λ / (1 − (1−λ)^n) · Σ (1−λ)^(n−i) M_i
    direct = lam / (1 - (1 - lam) ** n) * sum((1 - lam) ** (n - i) * maps[i - 1].astype(float) for i in range(1, n + 1))
    np.testing.assert_allclose(closed_form(maps, lam), direct, atol=1e-12)


def test_lambda_one_is_no_memory() -> None:
    maps, covs = random_maps(5)
    for decay in ("uniform", "observed"):
        mem = fold(maps, 1.0, decay, covs)
        assert mem.value().dtype == np.float32
        assert not mem.value().any()
    assert not closed_form(maps, 1.0).any()


def test_no_task_is_empty_memory() -> None:
    for decay in ("uniform", "observed"):
        mem = MemorialMap.empty(SHAPE, 0.5, decay)  # type: ignore[arg-type]
        assert mem.n == 0 and mem.value().shape == SHAPE and not mem.value().any()
    assert not closed_form([], 0.5, shape=SHAPE).any()
    with pytest.raises(ValueError, match="shape"):
        closed_form([], 0.5)


def test_small_lambda_tends_to_mean() -> None:
    maps, _ = random_maps(12)
    mean = np.mean(np.stack(maps).astype(float), axis=0)
    np.testing.assert_allclose(fold(maps, 1e-6).value(), mean, atol=1e-5)
    np.testing.assert_allclose(closed_form(maps, 1e-6), mean, atol=1e-5)


def test_recent_tasks_weigh_more() -> None:
    zeros, ones = np.zeros(SHAPE, np.float32), np.ones(SHAPE, np.float32)
    assert fold([zeros, ones], 0.5).value()[0, 0, 1] > 0.5
    assert fold([ones, zeros], 0.5).value()[0, 0, 1] < 0.5


def test_bad_lambda_and_shape_refused() -> None:
    for lam in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError, match="0 < λ ≤ 1"):
            MemorialMap.empty(SHAPE, lam)
    with pytest.raises(ValueError, match="decay mode"):
        MemorialMap.empty(SHAPE, 0.5, "sometimes")  # type: ignore[arg-type]
    mem = MemorialMap.empty(SHAPE, 0.5)
    with pytest.raises(ValueError, match="shape"):
        mem.add(np.zeros((6, 5, 3), np.float32))
    obs = MemorialMap.empty(SHAPE, 0.5, "observed")
    with pytest.raises(ValueError, match="coverage"):
        obs.add(np.zeros(SHAPE, np.float32), np.ones((5, 6), bool))


def test_observed_decay_leaves_uncovered_cells_unchanged() -> None:
    maps, covs = random_maps(6)
    mem = fold(maps[:5], 0.5, "observed", covs[:5])
    before = mem.copy()
    mem.add(maps[5], covs[5])
    unseen = ~covs[5]
    np.testing.assert_array_equal(mem.S[unseen], before.S[unseen])
    np.testing.assert_array_equal(mem.W[unseen], before.W[unseen])
    np.testing.assert_array_equal(mem.value()[unseen], before.value()[unseen])
    assert not np.array_equal(mem.value()[covs[5]], before.value()[covs[5]])


def test_observed_decay_keeps_what_an_unseen_task_would_erase() -> None:
    fridge = np.zeros(SHAPE, np.float32)
    fridge[2, 2, 3] = 1.0
    blind = np.zeros(SHAPE, np.float32)
    cov_blind = np.ones(SHAPE[:2], bool)
    cov_blind[2, 2] = False
    uniform = fold([fridge, blind, blind], 0.5)
    observed = fold([fridge, blind, blind], 0.5, "observed", [np.ones(SHAPE[:2], bool), cov_blind, cov_blind])
    assert observed.value()[2, 2, 3] == pytest.approx(1.0)
    assert uniform.value()[2, 2, 3] == pytest.approx(0.25 / 1.75)


def test_observed_equals_uniform_with_full_coverage() -> None:
    maps, _ = random_maps(10)
    full = [np.ones(SHAPE[:2], bool)] * 10
    for lam in (0.25, 0.75):
        np.testing.assert_allclose(fold(maps, lam, "observed", full).value(), fold(maps, lam).value(), atol=1e-7)


def test_observed_matches_its_closed_form_and_never_seen_is_zero() -> None:
    maps, covs = random_maps(15, seed=3)
    covs[0][0, 0] = False
    for c in covs:
        c[1, 1] = False
    for lam in (0.25, 0.5, 0.9):
        mem = fold(maps, lam, "observed", covs)
        np.testing.assert_allclose(mem.value(), closed_form(maps, lam, covs), atol=1e-6)
        assert not mem.value()[1, 1].any()


def test_critical_region_widens_with_k() -> None:
    maps, _ = random_maps(8)
    lam = 0.5
    memorial = fold(maps, lam).value()
    regions = [critical_region(memorial, 2, lam, k) for k in (0.5, 1, 2, 3, 5)]
    for small, big in zip(regions, regions[1:], strict=False):
        assert not (small & ~big).any()  # superset
    assert regions[-1].sum() > regions[0].sum()
    np.testing.assert_array_equal(regions[1], memorial[..., 2] > 0.5)


def test_critical_region_empty_for_lambda_one() -> None:
    ones = np.ones(SHAPE, np.float32)
    assert not critical_region(ones, 1, 1.0, 3).any()  # threshold 1^k = 1, nothing is > 1
    assert not critical_region(fold([ones], 1.0).value(), 1, 1.0, 3).any()
    with pytest.raises(ValueError, match="class id"):
        critical_region(ones, 0, 0.5, 3)


def test_observed_share_and_early_stop() -> None:
    region = np.zeros((4, 4), bool)
    region[0, :] = True
    seen = np.zeros((4, 4), bool)
    seen[0, :3] = True
    assert observed_share(region, seen) == pytest.approx(0.75)
    assert early_stop(region, seen, 0.75) and not early_stop(region, seen, 0.95)
    empty = np.zeros((4, 4), bool)
    everything = np.ones((4, 4), bool)
    assert observed_share(empty, everything) == 0.0
    assert not early_stop(empty, everything, 0.0)
    with pytest.raises(ValueError, match="shape"):
        observed_share(region, np.zeros((3, 4), bool))


def test_memory_modes() -> None:
    memorial = fold(random_maps(3)[0], 0.5).value()
    live = thesis_initial_map(memorial)
    np.testing.assert_array_equal(live, memorial)
    live[0, 0, 1] = 0.125  # the live map is a copy
    assert memorial[0, 0, 1] != 0.125
    prior = prior_channel(memorial)
    np.testing.assert_array_equal(prior, memorial)
    with pytest.raises(ValueError):
        prior[0, 0, 1] = 0.5


def test_region_agreement_counts_objects_where_memory_put_their_class() -> None:
    m = np.zeros((6, 5, 4), dtype=np.float32)
    m[1, 1, 1] = 0.9  # class 1 was seen at (1, 1)
    m[4, 3, 2] = 0.9  # class 2 at (4, 3); class 3 never
    lam, k = 0.5, 3.0
    # class 1 next to its place (within one cell), class 2 far from its place, class 3 not judged
    assert region_agreement(m, [1, 2, 3], [2, 0, 3], [2, 0, 3], lam, k) == (1, 2)
    assert region_agreement(m, [1], [3], [3], lam, k) == (0, 1)
    assert region_agreement(m, [1], [3], [3], lam, k, reach=2) == (1, 1)
    assert region_agreement(m, [], [], [], lam, k) == (0, 0)
    with pytest.raises(ValueError, match="classes"):
        region_agreement(m, [1, 2], [0], [0], lam, k)
    with pytest.raises(ValueError, match="shape"):
        region_agreement(m[..., 0], [1], [0], [0], lam, k)
