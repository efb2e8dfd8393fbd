"""The semantic labels of the simulated scenes: the project's label vocabulary (vista.labels),
re-exported where the simulator's users have always found it."""

from vista.labels import (
    BACKGROUND,
    CEILING,
    DEFAULT_LABELS,
    DOOR_FRAME,
    FLOOR,
    OBJECT_CLASSES,
    STRUCTURAL,
    STRUCTURAL_DESCRIPTIONS,
    WALL,
    Label,
    LabelTable,
)

__all__ = ["BACKGROUND", "CEILING", "DEFAULT_LABELS", "DOOR_FRAME", "FLOOR", "OBJECT_CLASSES", "STRUCTURAL",
           "STRUCTURAL_DESCRIPTIONS", "WALL", "Label", "LabelTable"]
