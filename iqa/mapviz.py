"""Pictures of maps: pseudocolor class layers (like the thesis's Tables 3-1/3-2) and occupancy grids."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from world.grid import GridSpec  # noqa: E402
from world.scene import Scene  # noqa: E402


def _extent(spec: GridSpec) -> tuple[float, float, float, float]:
    return (spec.origin_x, spec.origin_x + spec.width * spec.resolution,
            spec.origin_y, spec.origin_y + spec.height * spec.resolution)


LABEL_W, LABEL_H = 0.9, 0.22  # m a receptacle's name takes on a panel, about


def _footprint(center: Sequence[float], size: Sequence[float], yaw: float) -> np.ndarray:
    """The four corners (x, y) of a box's footprint."""
    c, s = np.cos(yaw), np.sin(yaw)
    half = np.array([[1, 1], [-1, 1], [-1, -1], [1, -1]]) * np.asarray(size[:2]) / 2
    return half @ np.array([[c, s], [-s, c]]) + np.asarray(center[:2])


def draw_layout(ax: plt.Axes, scene: Scene) -> None:
    """The home over a map: the room's walls, furniture and container outlines, each receptacle's name."""
    import matplotlib.patheffects as effects
    from matplotlib.patches import Polygon, Rectangle

    room = scene.room
    ax.add_patch(Rectangle((0.0, 0.0), room.size_x, room.size_y, fill=False, edgecolor="white", linewidth=1.2))
    for box in (*scene.furniture, *scene.containers):
        ax.add_patch(Polygon(_footprint(box.center, box.size, box.yaw), closed=True, fill=False,
                             edgecolor="white", linewidth=0.7, alpha=0.8))
    halo = [effects.withStroke(linewidth=2.0, foreground="black")]
    placed: list[tuple[float, float]] = []
    for r in sorted(scene.receptacles, key=lambda r: (-r.center[1], r.center[0])):
        x, y = float(r.center[0]), float(r.center[1])
        while any(abs(x - px) < LABEL_W and abs(y - py) < LABEL_H for px, py in placed):
            y -= LABEL_H  # below a label already there
        placed.append((x, y))
        ax.text(x, y, r.name.replace("_", " "), color="white", fontsize=7, ha="center", va="center",
                path_effects=halo)


def class_layers_png(layers: Sequence[np.ndarray], titles: Sequence[str], spec: GridSpec, path: Path,
                     suptitle: str = "", vmax: float = 1.0, scene: Scene | None = None, columns: int = 3) -> Path:
    """Pseudocolor pictures of 2D class layers (values 0..vmax), e.g. a memorial map over tasks, a grid of panels
    of `columns` per row, each drawn over the home's layout when `scene` is given."""
    n = max(len(layers), 1)
    cols = min(n, columns)
    rows = -(-n // cols)
    x0, x1, y0, y1 = _extent(spec)
    panel_w = 4.2
    panel_h = panel_w * (y1 - y0) / max(x1 - x0, 1e-6) + 0.7
    fig, axes = plt.subplots(rows, cols, figsize=(panel_w * cols + 1.2, panel_h * rows + 0.6), squeeze=False,
                             layout="constrained")
    image = None
    for ax in axes.flat[n:]:
        ax.axis("off")
    for ax, layer, title in zip(axes.flat, layers, titles, strict=False):
        image = ax.imshow(np.asarray(layer), origin="lower", extent=(x0, x1, y0, y1), cmap="viridis",
                          vmin=0.0, vmax=vmax, interpolation="nearest")
        if scene is not None:
            draw_layout(ax, scene)
            ax.set_xlim(x0, x1)
            ax.set_ylim(y0, y1)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("y (m)", fontsize=8)
        ax.tick_params(labelsize=7)
    if image is not None:
        fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.8, label="probability")
    if suptitle:
        fig.suptitle(suptitle, fontsize=11)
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
