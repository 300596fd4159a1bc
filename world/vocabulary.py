"""Object and receptacle vocabulary of IQUAD V1, with the label encoding of the simulated camera."""

from __future__ import annotations

OBJECT_CLASSES: tuple[str, ...] = (
    "spoon", "potato", "fork", "plate", "egg", "tomato", "bowl",
    "lettuce", "apple", "knife", "container", "bread", "mug",
)
RECEPTACLE_CLASSES: tuple[str, ...] = (
    "sink", "stove burner", "table top", "garbage can", "microwave", "fridge", "cabinet",
)
OPENABLE_RECEPTACLES: tuple[str, ...] = ("microwave", "fridge", "cabinet")

# Class ids follow IQUAD's constants.OBJECTS (1-based); 0 is "no class" (walls, floor, robot).
CLASS_NAMES: tuple[str, ...] = ("none", *OBJECT_CLASSES, *RECEPTACLE_CLASSES)
CLASS_IDS: dict[str, int] = {name: i for i, name in enumerate(CLASS_NAMES)}
RECEPTACLE_IDS: frozenset[int] = frozenset(CLASS_IDS[n] for n in RECEPTACLE_CLASSES)

# A camera label pixel holds class_id * LABEL_STRIDE + instance number (instance number < LABEL_STRIDE).
LABEL_STRIDE = 256


def class_id(name: str) -> int:
    """Return the class id of a vocabulary name, raising KeyError with the supported names."""
    try:
        return CLASS_IDS[name]
    except KeyError:
        raise KeyError(f"unknown class {name!r}; known: {', '.join(CLASS_NAMES[1:])}") from None


def object_class(name: str) -> str:
    """The name, if it is an object class of the vocabulary; ValueError naming the known ones otherwise."""
    if name not in OBJECT_CLASSES:
        raise ValueError(f"unknown object class {name!r}; known: {', '.join(OBJECT_CLASSES)}")
    return name


def receptacle_class(name: str) -> str:
    """The name, if it is a receptacle class of the vocabulary; ValueError naming the known ones otherwise."""
    if name not in RECEPTACLE_CLASSES:
        raise ValueError(f"unknown receptacle class {name!r}; known: {', '.join(RECEPTACLE_CLASSES)}")
    return name


def encode_label(cls_id: int, instance: int) -> int:
    """Pack a class id and an instance number into one camera label value."""
    if not 0 <= instance < LABEL_STRIDE:
        raise ValueError(f"instance number {instance} out of range 0..{LABEL_STRIDE - 1}")
    return cls_id * LABEL_STRIDE + instance


def decode_label(label: int) -> tuple[int, int]:
    """Split a camera label value into (class id, instance number)."""
    return label // LABEL_STRIDE, label % LABEL_STRIDE
