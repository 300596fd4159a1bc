"""Primitive shapes, sizes and colors of the 13 object classes."""

from __future__ import annotations

import math
from dataclasses import dataclass

from world.geometry import SolidKind
from world.vocabulary import OBJECT_CLASSES

# Clearance kept between an object's footprint and the edge of its region.
FIT_MARGIN = 0.005


@dataclass(frozen=True)
class ObjectShape:
    """One object class as a primitive: `size` follows `Solid` ((r, r, r) sphere, (r, r, h) cylinder)."""

    kind: SolidKind
    size: tuple[float, float, float]
    color: tuple[float, float, float]

    @property
    def height(self) -> float:
        """Full height of the object standing upright."""
        return 2.0 * self.size[0] if self.kind == "sphere" else self.size[2]

    @property
    def round(self) -> bool:
        """True when the footprint is a circle (sphere, cylinder)."""
        return self.kind != "box"

    @property
    def half_xy(self) -> tuple[float, float]:
        """Half extents of the footprint along the object's local x and y."""
        if self.round:
            return self.size[0], self.size[0]
        return self.size[0] / 2.0, self.size[1] / 2.0

    def half_extents_at(self, yaw: float) -> tuple[float, float]:
        """Half extents of the footprint's axis-aligned bound after rotating it by `yaw`."""
        hx, hy = self.half_xy
        if self.round:
            return hx, hy
        c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
        return c * hx + s * hy, s * hx + c * hy


OBJECT_SHAPES: dict[str, ObjectShape] = {
    "spoon": ObjectShape("box", (0.17, 0.04, 0.02), (0.78, 0.78, 0.80)),
    "potato": ObjectShape("sphere", (0.04, 0.04, 0.04), (0.62, 0.46, 0.26)),
    "fork": ObjectShape("box", (0.18, 0.03, 0.02), (0.55, 0.58, 0.62)),
    "plate": ObjectShape("cylinder", (0.11, 0.11, 0.02), (0.95, 0.95, 0.92)),
    "egg": ObjectShape("sphere", (0.025, 0.025, 0.025), (0.96, 0.90, 0.78)),
    "tomato": ObjectShape("sphere", (0.035, 0.035, 0.035), (0.92, 0.22, 0.08)),
    "bowl": ObjectShape("cylinder", (0.08, 0.08, 0.06), (0.20, 0.40, 0.80)),
    "lettuce": ObjectShape("sphere", (0.08, 0.08, 0.08), (0.45, 0.78, 0.30)),
    "apple": ObjectShape("sphere", (0.04, 0.04, 0.04), (0.70, 0.05, 0.18)),
    "knife": ObjectShape("box", (0.20, 0.025, 0.02), (0.30, 0.30, 0.32)),
    "container": ObjectShape("box", (0.16, 0.11, 0.08), (0.30, 0.72, 0.75)),
    "bread": ObjectShape("box", (0.25, 0.12, 0.10), (0.80, 0.60, 0.30)),
    "mug": ObjectShape("cylinder", (0.04, 0.04, 0.10), (0.90, 0.50, 0.10)),
}
assert tuple(OBJECT_SHAPES) == OBJECT_CLASSES


def fits_region(cls: str, region_size: tuple[float, float, float], margin: float = FIT_MARGIN) -> bool:
    """Whether an object of class `cls` fits a region of full extents `region_size` (axis-aligned or 90°)."""
    shape = OBJECT_SHAPES[cls]
    if shape.height > region_size[2]:
        return False
    hx, hy = shape.half_xy
    ax, ay = region_size[0] / 2.0 - margin, region_size[1] / 2.0 - margin
    return (hx <= ax and hy <= ay) or (hy <= ax and hx <= ay)
