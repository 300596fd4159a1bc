"""Pictures of maps: pseudocolor class layers (like the thesis's Tables 3-1/3-2) and occupancy grids."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from world.grid import GridSpec  # noqa: E402


def _extent(spec: GridSpec) -> tuple[float, float, float, float]:
    return (spec.origin_x, spec.origin_x + spec.width * spec.resolution,
            spec.origin_y, spec.origin_y + spec.height * spec.resolution)


def class_layers_png(layers: Sequence[np.ndarray], titles: Sequence[str], spec: GridSpec, path: Path,
                     suptitle: str = "", vmax: float = 1.0) -> Path:
    """A row of pseudocolor pictures of 2D class layers (values 0..vmax), e.g. a memorial map over tasks."""
    n = max(len(layers), 1)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n + 0.8, 3.4), squeeze=False)
    image = None
    for ax, layer, title in zip(axes[0], layers, titles, strict=True):
        image = ax.imshow(np.asarray(layer), origin="lower", extent=_extent(spec), cmap="viridis",
                          vmin=0.0, vmax=vmax, interpolation="nearest")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("x (m)", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel("y (m)", fontsize=8)
    if image is not None:
        fig.colorbar(image, ax=axes[0].tolist(), shrink=0.8)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def occupancy_png(data: np.ndarray, spec: GridSpec, path: Path, title: str = "occupancy") -> Path:
    """A picture of an occupancy grid (int8: -1 unknown grey, 0 free white, 100 occupied black)."""
    grid = np.asarray(data, dtype=float).reshape(spec.shape)
    shown = np.where(grid < 0, 0.5, 1.0 - grid / 100.0)
    fig, ax = plt.subplots(figsize=(5, 5))
    ax.imshow(shown, origin="lower", extent=_extent(spec), cmap="gray", vmin=0, vmax=1, interpolation="nearest")
    ax.set_title(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
