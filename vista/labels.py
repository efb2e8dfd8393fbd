"""The project's semantic label vocabulary: id -> name and a short description.

A stage-neutral module: the simulator writes these ids (vista.sim), bags and datasets carry
label tables (vista.robot.bag, vista.data), the label-text encoder embeds the descriptions and
weighs the structural classes (vista.semantic.encoders). `vista.sim.labels` re-exports it.

Every triangle of a scene carries a label id. Id 0 means "nothing" and is what the renderer
writes where a ray misses the scene. Ids 1-4 are the structural classes (wall, floor, ceiling,
door frame); the object classes follow. The descriptions are what the `label-text` semantic
encoder embeds, so they are written like captions ("a wooden step ladder"), not like codes.

Label ids are per class, not per instance: every chair in a scene shares the label "chair".
A scene places exactly one instance of its target's class, so the target's label is unique.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class Label:
    """One semantic class.

    Attributes:
        id: integer label id written into label images (0 = nothing / background).
        name: short unique class name ("traffic cone").
        description: a caption for text encoders ("an orange traffic cone with white stripes").
    """

    id: int
    name: str
    description: str


class LabelTable(Mapping[int, Label]):
    """An immutable mapping label id -> `Label` with lookup by name and a JSON form."""

    def __init__(self, labels: list[Label] | tuple[Label, ...]):
        by_id: dict[int, Label] = {}
        by_name: dict[str, Label] = {}
        for label in labels:
            if not isinstance(label, Label):
                raise ValueError(f"labels: expected Label entries, got {type(label).__name__}")
            if isinstance(label.id, bool) or not isinstance(label.id, int) or label.id < 0:
                raise ValueError(f"labels: id must be a non-negative int, got {label.id!r} for {label.name!r}")
            if label.id in by_id:
                raise ValueError(f"labels: duplicate id {label.id} ({by_id[label.id].name!r}, {label.name!r})")
            if label.name in by_name:
                raise ValueError(f"labels: duplicate name {label.name!r}")
            by_id[label.id] = label
            by_name[label.name] = label
        self._by_id = dict(sorted(by_id.items()))
        self._by_name = by_name

    def __getitem__(self, label_id: int) -> Label:
        try:
            return self._by_id[int(label_id)]
        except KeyError:
            raise KeyError(f"label id {label_id} is not in the table (ids {list(self._by_id)})") from None

    def __iter__(self) -> Iterator[int]:
        return iter(self._by_id)

    def __len__(self) -> int:
        return len(self._by_id)

    def __repr__(self) -> str:
        return f"LabelTable({', '.join(f'{k}: {v.name!r}' for k, v in self._by_id.items())})"

    def __eq__(self, other) -> bool:
        return isinstance(other, LabelTable) and list(self._by_id.values()) == list(other._by_id.values())

    __hash__ = None

    def names(self) -> list[str]:
        """Class names in id order."""
        return [label.name for label in self._by_id.values()]

    def descriptions(self) -> list[str]:
        """Descriptions in id order."""
        return [label.description for label in self._by_id.values()]

    def by_name(self, name: str) -> Label:
        """The label called `name`; ValueError listing the known names otherwise."""
        try:
            return self._by_name[name]
        except KeyError:
            raise ValueError(f"label name {name!r} is unknown; expected one of {self.names()}") from None

    def max_id(self) -> int:
        return max(self._by_id) if self._by_id else 0

    def to_dict(self) -> dict:
        return {"labels": [{"id": l.id, "name": l.name, "description": l.description} for l in self._by_id.values()]}

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data) -> LabelTable:
        if not isinstance(data, dict) or not isinstance(data.get("labels"), list):
            raise ValueError("label table: expected an object with a 'labels' list")
        labels = []
        for index, entry in enumerate(data["labels"]):
            if not isinstance(entry, dict) or not {"id", "name", "description"} <= set(entry):
                raise ValueError(f"label table: labels[{index}] needs 'id', 'name' and 'description'")
            if isinstance(entry["id"], bool) or not isinstance(entry["id"], int):
                raise ValueError(f"label table: labels[{index}].id: expected an int, got {entry['id']!r}")
            labels.append(Label(entry["id"], str(entry["name"]), str(entry["description"])))
        return cls(labels)

    @classmethod
    def from_json(cls, text: str) -> LabelTable:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as error:
            raise ValueError(f"label table: malformed JSON ({error})") from error
        return cls.from_dict(data)


BACKGROUND = 0
WALL = 1
FLOOR = 2
CEILING = 3
DOOR_FRAME = 4

_LABELS = [
    Label(BACKGROUND, "nothing", "empty space with nothing in it"),
    Label(WALL, "wall", "a painted interior wall"),
    Label(FLOOR, "floor", "a tiled floor"),
    Label(CEILING, "ceiling", "a white ceiling"),
    Label(DOOR_FRAME, "door frame", "a wooden door frame"),
    Label(5, "ladder", "a wooden step ladder"),
    Label(6, "sofa", "a soft fabric sofa to sit on"),
    Label(7, "wagon", "a red toy wagon with wheels and a handle"),
    Label(8, "person", "a person standing upright"),
    Label(9, "chair", "a wooden chair with a backrest"),
    Label(10, "table", "a wooden table with four legs"),
    Label(11, "plant", "a green potted plant"),
    Label(12, "traffic cone", "an orange traffic cone with white stripes"),
    Label(13, "shelf", "a bookshelf with several shelves"),
    Label(14, "box", "a cardboard box"),
]

DEFAULT_LABELS = LabelTable(_LABELS)
"""The label table every procedural scene uses."""

STRUCTURAL = ("wall", "floor", "ceiling", "door frame")
OBJECT_CLASSES = tuple(label.name for label in _LABELS[5:])
STRUCTURAL_DESCRIPTIONS = frozenset([DEFAULT_LABELS[BACKGROUND].description]
                                    + [DEFAULT_LABELS.by_name(name).description for name in STRUCTURAL])
"""Descriptions of "nothing" and the structural classes: the pixels the label-text encoder's
`object_weight` counts once (every other label is an object)."""
