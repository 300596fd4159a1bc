"""Map pictures a person reads: the home's layout under the maps, panels in a grid."""

from __future__ import annotations

import numpy as np

from iqa.mapviz import class_layers_png, draw_layout, plt
from world.grid import GridSpec
from world.scene import DEFAULT_SCENE, load_scene


def test_the_layout_names_every_receptacle_once_without_two_names_on_one_another() -> None:
    scene = load_scene(DEFAULT_SCENE)
    fig, ax = plt.subplots()
    draw_layout(ax, scene)
    labels = {t.get_text(): t.get_position() for t in ax.texts}
    plt.close(fig)
    assert set(labels) == {r.name.replace("_", " ") for r in scene.receptacles}
    spots = list(labels.values())
    assert all(abs(a[0] - b[0]) >= 0.9 or abs(a[1] - b[1]) >= 0.22 for i, a in enumerate(spots) for b in spots[i + 1:])
    assert len(ax.patches) == 1 + len(scene.furniture) + len(scene.containers)  # the room and each footprint


def test_seven_panels_make_a_grid_of_three_columns(tmp_path) -> None:
    spec = GridSpec(0.0, 0.0, 0.25, 24, 20)
    path = class_layers_png([np.zeros((20, 24))] * 7, [f"after task {i}" for i in range(7)], spec,
                            tmp_path / "grid.png", scene=load_scene(DEFAULT_SCENE))
    from PIL import Image

    width, height = Image.open(path).size
    assert width > height > width / 2  # three columns, three rows of wider-than-tall panels
