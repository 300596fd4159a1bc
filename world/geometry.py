"""Rigid primitive solids: the one geometry description shared by DART, the ray caster and rerun."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

SolidKind = Literal["box", "sphere", "cylinder"]


def pose_xyz_yaw(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    """Homogeneous 4x4 transform of a translation and a rotation about +z."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = (x, y, z)
    return T


@dataclass(frozen=True)
class Solid:
    """One rigid primitive in the world frame.

    `size` is the full extent for a box (sx, sy, sz), (r, r, r) for a sphere and
    (r, r, height) for a cylinder along its local z. `label` is the camera label value
    (see `world.vocabulary.encode_label`; 0 for structure that is no class).
    """

    name: str
    kind: SolidKind
    size: tuple[float, float, float]
    pose: np.ndarray = field(repr=False)
    color: tuple[float, float, float] = (0.7, 0.7, 0.7)
    label: int = 0

    def moved(self, pose: np.ndarray) -> Solid:
        """The same solid at another pose."""
        return Solid(self.name, self.kind, self.size, pose, self.color, self.label)
