"""Memorial semantic map (thesis eq. 3.2), critical regions (eq. 3.4) and early stop: pure numpy.

Conventions
-----------
A task's semantic map is ``M[row, col, c]`` (float32 in [0, 1], shape (H, W, C), class id c, index 0
unused). With the maps ``M_1..M_n`` of the n finished tasks in a home and a decay ``0 < λ ≤ 1``,
eq. 3.2 gives the memory at the start of task n+1::

    M*_{n+1} = Σ_i (1−λ)^(n−i) M_i / Σ_i (1−λ)^(n−i)

computed by the recursion ``S_n = (1−λ) S_{n−1} + M_n``, ``W_n = (1−λ) W_{n−1} + 1``,
``M* = S_n / W_n`` (S_0 = 0, W_0 = 0): O(H·W·C) per task whatever n is.

* λ is the share *forgotten* per task (1−λ is kept), as in the thesis's text. The thesis's code
  multiplies the memory by λ instead (λ = share kept); we follow the text.
* λ = 1 means **no memory**: the memorial map is all zeros (the memoryless baseline of the thesis),
  not the literal formula's value M_n.
* n = 0 (no finished task) gives an empty memory: all zeros.
* λ → 0 tends to the plain mean of M_1..M_n (eq. 3.3).

Two decay modes
---------------
``"uniform"`` (eq. 3.2 as written): every task ages every cell, W is a scalar.
``"observed"``: a task ages a cell only where its coverage saw it: on covered cells
``S = (1−λ) S + M`` and ``W = (1−λ) W + 1``; elsewhere S and W are unchanged, so W is per cell
(H, W). A task that never looked at the fridge does not erase what memory knows about it.
A cell no task ever covered has W = 0 and memory 0. With coverage all True both modes agree.

Critical region (eq. 3.4): ``R = {cells : M*[..., o] > λ^k}`` for the target class o and a
duration constant k (larger k lowers the threshold and widens R). With λ = 1 the threshold is 1,
so R is always empty and the memoryless baseline never early-stops.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Decay = Literal["uniform", "observed"]
DECAYS: tuple[str, ...] = ("uniform", "observed")


def check_lam(lam: float) -> float:
    """Return λ as a float, raising ValueError unless 0 < λ ≤ 1."""
    lam = float(lam)
    if not 0.0 < lam <= 1.0:
        raise ValueError(f"decay λ must satisfy 0 < λ ≤ 1, got {lam}")
    return lam


def check_decay(decay: str) -> Decay:
    """Return the decay mode, raising ValueError unless it is 'uniform' or 'observed'."""
    if decay not in DECAYS:
        raise ValueError(f"decay mode must be one of {DECAYS}, got {decay!r}")
    return decay  # type: ignore[return-value]


def _check_map(probs: np.ndarray, shape: tuple[int, int, int]) -> np.ndarray:
    """The task map as an array of the memory's shape."""
    probs = np.asarray(probs)
    if probs.shape != shape:
        raise ValueError(f"task map has shape {probs.shape}, memory expects {shape}")
    return probs


def _check_coverage(coverage: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    """The coverage as a bool (H, W) array (all True when None)."""
    if coverage is None:
        return np.ones(shape, dtype=bool)
    coverage = np.asarray(coverage)
    if coverage.shape != shape:
        raise ValueError(f"coverage has shape {coverage.shape}, memory expects {shape}")
    return coverage.astype(bool, copy=False)


@dataclass
class MemorialMap:
    """Running sums (S, W) of the memorial map of one home for one λ and decay mode."""

    lam: float
    decay: Decay
    S: np.ndarray  # float64 (H, W, C)
    W: np.ndarray  # float64, shape () for "uniform", (H, W) for "observed"
    n: int = 0
    _keep: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        """Validate λ, the mode and the shapes of S and W."""
        self.lam = check_lam(self.lam)
        self.decay = check_decay(self.decay)
        self.S = np.asarray(self.S, dtype=np.float64)
        self.W = np.asarray(self.W, dtype=np.float64)
        if self.S.ndim != 3:
            raise ValueError(f"S must have shape (H, W, C), got {self.S.shape}")
        want = () if self.decay == "uniform" else self.S.shape[:2]
        if self.W.shape != want:
            raise ValueError(f"W must have shape {want} for decay {self.decay!r}, got {self.W.shape}")
        self._keep = 1.0 - self.lam

    @classmethod
    def empty(cls, shape: tuple[int, int, int], lam: float, decay: Decay = "uniform") -> MemorialMap:
        """Memory with no finished task (n = 0) for maps of shape (H, W, C)."""
        h, w, c = (int(s) for s in shape)
        W = np.zeros(() if decay == "uniform" else (h, w))
        return cls(lam, decay, np.zeros((h, w, c)), W)

    @property
    def shape(self) -> tuple[int, int, int]:
        """Shape (H, W, C) of the maps."""
        return tuple(self.S.shape)  # type: ignore[return-value]

    def add(self, task_probs: np.ndarray, coverage: np.ndarray | None = None) -> None:
        """Fold one finished task's map in (O(H·W·C), independent of n); coverage is used by 'observed'."""
        probs = _check_map(task_probs, self.shape)
        if self.decay == "uniform":
            self.S *= self._keep
            self.S += probs
            self.W = np.asarray(self._keep * self.W + 1.0)
        else:
            seen = _check_coverage(coverage, self.shape[:2])
            self.S[seen] = self._keep * self.S[seen] + probs[seen]
            self.W[seen] = self._keep * self.W[seen] + 1.0
        self.n += 1

    def value(self) -> np.ndarray:
        """The memorial map M* (float32, (H, W, C)): S / W, zeros for λ = 1 or where W = 0."""
        if self.lam >= 1.0 or self.n == 0:
            return np.zeros(self.shape, dtype=np.float32)
        if self.decay == "uniform":
            return (self.S / self.W).astype(np.float32)
        W = self.W[..., None]
        out = np.divide(self.S, W, out=np.zeros_like(self.S), where=W > 0)
        return out.astype(np.float32)

    def copy(self) -> MemorialMap:
        """An independent copy."""
        return MemorialMap(self.lam, self.decay, self.S.copy(), self.W.copy(), self.n)


def closed_form(
    maps: Sequence[np.ndarray],
    lam: float,
    coverages: Sequence[np.ndarray] | None = None,
    shape: tuple[int, int, int] | None = None,
) -> np.ndarray:
    """Eq. 3.2 evaluated directly (float64); with coverages, the 'observed' mode's per-cell ages."""
    lam = check_lam(lam)
    if len(maps) == 0:
        if shape is None:
            raise ValueError("closed_form of no maps needs the map shape")
        return np.zeros(shape)
    stack = np.stack([np.asarray(m, dtype=np.float64) for m in maps])  # (n, H, W, C)
    if lam >= 1.0:
        return np.zeros(stack.shape[1:])
    n = stack.shape[0]
    if coverages is None:
        weights = (1.0 - lam) ** (n - 1 - np.arange(n, dtype=np.float64))
        return np.tensordot(weights, stack, axes=1) / weights.sum()
    cov = np.stack([np.asarray(c, dtype=bool) for c in coverages]).astype(np.int64)  # (n, H, W)
    later = np.flip(np.cumsum(np.flip(cov, 0), 0), 0) - cov  # covered tasks after i, per cell
    weights = cov * (1.0 - lam) ** later
    total = weights.sum(0)[..., None]
    num = (weights[..., None] * stack).sum(0)
    return np.divide(num, total, out=np.zeros_like(num), where=total > 0)


def critical_region(memorial: np.ndarray, cls_id: int, lam: float, k: float) -> np.ndarray:
    """Eq. 3.4: bool (H, W) cells where M*[..., cls_id] > λ^k (empty for λ = 1)."""
    lam = check_lam(lam)
    memorial = np.asarray(memorial)
    if memorial.ndim != 3:
        raise ValueError(f"memorial map must have shape (H, W, C), got {memorial.shape}")
    if not 1 <= cls_id < memorial.shape[2]:
        raise ValueError(f"class id {cls_id} out of range 1..{memorial.shape[2] - 1}")
    return memorial[..., cls_id] > lam ** float(k)


def region_agreement(memorial: np.ndarray, cls_ids: Sequence[int], rows: Sequence[int], cols: Sequence[int],
                     lam: float, k: float, reach: int = 1) -> tuple[int, int]:
    """How far the memory can be trusted in this task: of the objects seen (class ids and grid cells), how
    many lie within `reach` cells of their class's critical region, and how many were judged (those of a
    class whose region is not empty; the others say nothing either way)."""
    memorial = np.asarray(memorial)
    if memorial.ndim != 3:
        raise ValueError(f"memorial map must have shape (H, W, C), got {memorial.shape}")
    if not len(cls_ids) == len(rows) == len(cols):
        raise ValueError(f"got {len(cls_ids)} classes for {len(rows)} rows and {len(cols)} cols")
    agree = judged = 0
    for cls in sorted(set(int(c) for c in cls_ids)):
        region = critical_region(memorial, cls, lam, k)
        if not region.any():
            continue
        for c, r, q in zip(cls_ids, rows, cols, strict=True):
            if int(c) != cls:
                continue
            judged += 1
            agree += bool(region[max(r - reach, 0):r + reach + 1, max(q - reach, 0):q + reach + 1].any())
    return agree, judged


def observed_share(region: np.ndarray, seen: np.ndarray) -> float:
    """Share of the region's cells seen in this task (0.0 for an empty region)."""
    region = np.asarray(region, dtype=bool)
    seen = np.asarray(seen, dtype=bool)
    if region.shape != seen.shape:
        raise ValueError(f"region has shape {region.shape} but seen has {seen.shape}")
    size = int(region.sum())
    return float((region & seen).sum()) / size if size else 0.0


def early_stop(region: np.ndarray, seen: np.ndarray, theta: float) -> bool:
    """True when a non-empty critical region is observed to a share ≥ θ (never for an empty one)."""
    region = np.asarray(region, dtype=bool)
    return bool(region.any()) and observed_share(region, seen) >= theta


def thesis_initial_map(memorial: np.ndarray) -> np.ndarray:
    """The thesis's mode: the live semantic map of the new task starts as a (writable) copy of M*."""
    return np.array(memorial, dtype=np.float32, copy=True)


def prior_channel(memorial: np.ndarray) -> np.ndarray:
    """The prior mode: M* as a read-only prior that steers the planner, never fused into evidence.

    The live map then starts empty (zeros) and holds only this task's detections, so the answer
    rests on this task's evidence while the planner reads where the target usually is from here.
    """
    prior = np.array(memorial, dtype=np.float32, copy=True)
    prior.flags.writeable = False
    return prior
