"""The explore study's results.json: the episode record's JSON schema, validation, the run's
document and its table. (The record itself is vista.explore's `EpisodeResult.to_dict()`.)

    record = result.to_dict()                 # the episode record (JSON-ready)
    validate_episode(record)                  # jsonschema check of a record (ValueError naming the field)
    results = Results(out / "results.json", header)   # one document per run directory
    results.add(record)                       # appended and rewritten atomically (vista.study.results)
    read_episodes(path)                       # the records of a results.json, validated

A run directory's results.json is the document every study of the project writes (docs/study.md):
{"schema": "vista.explore/3", "code", "device", "protocol", "complete", "trials": [...]}, one
trial per episode (the run's methods on its scene, query and seed), identified by its
`episode` field (the method's name), so vista.study's resume and collection tools read it.

Schema decisions: times in simulated seconds, lengths in metres; `ttr` is null unless
`success`; `failure` is one of FAILURES (null on success); `shortest_path` null when no goal
region exists; every detection of every map update is listed with its position (centroid, box),
confidence (mean / max relevance), size, view sectors, whether it was confirmed and whether it
lies within the success radius of an instance; per-replan timings are wall seconds.

Schema history (every version is read by validate_results and the report; runs write the
current one, and a rerun never keeps trials of another version, vista.study.resume):
- "vista.explore/3": per detection `observed_relevance` (the relevance the camera observed in
  its voxels, null when none was observed there) and `observations` (the pixels behind it), the
  stopping rule's "observed" test (vista.plan.detect).
- "vista.explore/2": the perception trace (vista.explore.trace): `trace` (min_pixels, label_ids,
  per-frame target pixels, the event times), per replan `target_max_relevance` and
  `target_view_sectors`, per detection `failed` (the rules of vista.plan.CONFIRM_RULES it
  failed; empty exactly when confirmed).
- "vista.explore/1": without them.
"""

from __future__ import annotations

import copy
import pathlib

from vista.explore.state import FAILURES
from vista.plan.detect import CONFIRM_RULES

__all__ = ["EARLIER_SCHEMAS", "EPISODE_SCHEMA", "EPISODE_SCHEMAS", "FAILURES", "SCHEMA", "Results",
           "episode_table", "read_episodes", "validate_episode", "validate_results"]

SCHEMA = "vista.explore/3"
EARLIER_SCHEMAS = ("vista.explore/2", "vista.explore/1")  # no observed relevance; no perception trace either

_NUMBER = {"type": "number"}
_COUNT = {"type": "integer", "minimum": 0}
_SECONDS = {"type": "number", "minimum": 0}
_OPTIONAL_SECONDS = {"type": ["number", "null"], "minimum": 0}
_VEC3 = {"type": "array", "items": _NUMBER, "minItems": 3, "maxItems": 3}
_SERIES = {"type": "array", "items": _NUMBER}

_DETECTION_1 = {
    "type": "object",
    "required": ["time", "update", "centroid", "lower", "upper", "voxel_count", "mean_relevance", "max_relevance",
                 "view_bins", "confirmed", "distance", "correct"],
    "properties": {
        "time": _SECONDS, "update": _COUNT, "centroid": _VEC3, "lower": _VEC3, "upper": _VEC3,
        "voxel_count": {"type": "integer", "minimum": 1}, "mean_relevance": _NUMBER, "max_relevance": _NUMBER,
        "view_bins": _COUNT, "confirmed": {"type": "boolean"}, "distance": {"type": ["number", "null"], "minimum": 0},
        "correct": {"type": "boolean"},
    },
}

_REPLAN_1 = {
    "type": "object",
    "required": ["index", "time", "planned", "map_seconds", "detect_seconds", "gaussians", "occupied", "detections",
                 "target_voxels", "target_relevance", "other_relevance_p99"],
    "properties": {
        "index": _COUNT, "time": _SECONDS, "planned": {"type": "boolean"}, "map_seconds": _SECONDS,
        "detect_seconds": _SECONDS, "plan_seconds": _SECONDS, "gaussians": _COUNT, "occupied": _COUNT,
        "detections": _COUNT, "score": _NUMBER, "candidates": _COUNT, "target_voxels": _COUNT,
        "target_relevance": {"type": ["number", "null"]}, "other_relevance_p99": {"type": ["number", "null"]},
        "timings": {"type": "object", "additionalProperties": _SECONDS},
    },
}

EPISODE_SCHEMA_1 = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "VISTA object-search episode",
    "type": "object",
    "required": ["episode", "complete", "method", "params", "scene", "query", "target", "seed", "device", "success",
                 "failure", "ttr", "end_time", "spl", "path_length", "shortest_path", "target_instances", "found",
                 "detections", "replans", "planner_errors", "collisions", "frames", "train_steps", "gaussians",
                 "init_time", "wall_seconds", "wall_breakdown", "real_time_factor", "target_room_entry",
                 "min_target_distance", "trajectory", "robot", "config", "notes"],
    "properties": {
        "episode": {"type": "string", "minLength": 1},
        "complete": {"const": True},
        "method": {"type": "string", "minLength": 1},
        "params": {"type": "object"},
        "scene": {"type": "object", "required": ["name", "seed", "layout", "target", "distance_class", "start"]},
        "query": {"type": "string", "minLength": 1},
        "target": {"type": "string", "minLength": 1},
        "seed": _COUNT,
        "device": {"type": "string"},
        "success": {"type": "boolean"},
        "failure": {"enum": [*FAILURES, None]},
        "ttr": _OPTIONAL_SECONDS,
        "end_time": _SECONDS,
        "spl": {"type": "number", "minimum": 0, "maximum": 1},
        "path_length": _SECONDS,
        "shortest_path": {"type": ["number", "null"], "minimum": 0},
        "target_instances": _COUNT,
        "found": {"oneOf": [{"type": "null"}, _DETECTION_1]},
        "detections": {"type": "array", "items": _DETECTION_1},
        "replans": {"type": "array", "items": _REPLAN_1},
        "planner_errors": {"type": "array", "items": {"type": "string"}},
        "collisions": _COUNT,
        "frames": _COUNT,
        "train_steps": _COUNT,
        "gaussians": _COUNT,
        "init_time": _SECONDS,
        "wall_seconds": _SECONDS,
        "wall_breakdown": {"type": "object", "required": ["render", "train", "map", "detect", "plan", "robot"],
                           "additionalProperties": _SECONDS},
        "real_time_factor": {"type": ["number", "null"], "minimum": 0},
        "target_room_entry": _OPTIONAL_SECONDS,
        "min_target_distance": {"type": ["number", "null"], "minimum": 0},
        "trajectory": {"type": "object", "required": ["time", "x", "y", "yaw"],
                       "properties": {"time": _SERIES, "x": _SERIES, "y": _SERIES, "yaw": _SERIES}},
        "robot": {"enum": ["sim", "wall"]},
        "config": {"type": "object"},
        "notes": {"type": "array", "items": {"type": "string"}},
    },
    # The outcome fields must agree with each other.
    "allOf": [
        {"if": {"properties": {"success": {"const": True}}},
         "then": {"properties": {"failure": {"const": None}, "ttr": {"type": "number"}, "found": {"type": "object"}}},
         "else": {"properties": {"failure": {"enum": list(FAILURES)}, "ttr": {"const": None}, "spl": {"const": 0}}}},
    ],
}


def _extended(base: dict, required: list[str], properties: dict, all_of: list[dict] = ()) -> dict:
    out = copy.deepcopy(base)
    out["required"] = [*out["required"], *required]
    out["properties"].update(properties)
    if all_of:
        out["allOf"] = [*out.get("allOf", []), *all_of]
    return out


# vista.explore/2: the perception trace.
_DETECTION_2 = _extended(
    _DETECTION_1, ["failed"],
    {"failed": {"type": "array", "items": {"enum": list(CONFIRM_RULES)}, "uniqueItems": True}},
    [{"if": {"properties": {"confirmed": {"const": True}}},  # failed rules <=> not confirmed
      "then": {"properties": {"failed": {"maxItems": 0}}}, "else": {"properties": {"failed": {"minItems": 1}}}}])
_REPLAN = _extended(_REPLAN_1, ["target_max_relevance", "target_view_sectors"],
                    {"target_max_relevance": {"type": ["number", "null"]}, "target_view_sectors": _COUNT})
_TRACE = {
    "type": "object",
    "required": ["min_pixels", "label_ids", "frames", "events"],
    "properties": {
        "min_pixels": {"type": "integer", "minimum": 1},
        "label_ids": {"type": "array", "items": _COUNT},
        "frames": {"type": "object", "required": ["time", "target_pixels"],
                   "properties": {"time": _SERIES, "target_pixels": {"type": "array", "items": _COUNT}}},
        "events": {"type": "object", "required": ["first_pixels", "first_voxels", "first_detection", "confirmation"],
                   "additionalProperties": _OPTIONAL_SECONDS},
    },
}
EPISODE_SCHEMA_2 = _extended(EPISODE_SCHEMA_1, ["trace", "budget"], {
    "budget": {"type": "number", "exclusiveMinimum": 0},
    "found": {"oneOf": [{"type": "null"}, _DETECTION_2]},
    "detections": {"type": "array", "items": _DETECTION_2},
    "replans": {"type": "array", "items": _REPLAN},
    "trace": _TRACE,
})
# vista.explore/3: the observed relevance of every detection.
_DETECTION = _extended(_DETECTION_2, ["observed_relevance", "observations"],
                       {"observed_relevance": {"type": ["number", "null"]},
                        "observations": {"type": "number", "minimum": 0}})
EPISODE_SCHEMA = _extended(EPISODE_SCHEMA_2, [], {
    "found": {"oneOf": [{"type": "null"}, _DETECTION]},
    "detections": {"type": "array", "items": _DETECTION},
})
EPISODE_SCHEMAS = {SCHEMA: EPISODE_SCHEMA, "vista.explore/2": EPISODE_SCHEMA_2, "vista.explore/1": EPISODE_SCHEMA_1}


def _message(error) -> str:
    where = "/".join(str(p) for p in error.absolute_path) or "(top level)"
    return f"{where}: {error.message}"


def validate_episode(record: dict, schema: str = SCHEMA) -> None:
    """Check an episode record against the episode schema of results version `schema` (default
    the current EPISODE_SCHEMA); ValueError naming the first bad field."""
    import jsonschema

    if not isinstance(record, dict):
        raise ValueError(f"episode: expected a JSON object, got {type(record).__name__}")
    if schema not in EPISODE_SCHEMAS:
        raise ValueError(f"schema: expected one of {list(EPISODE_SCHEMAS)}, got {schema!r}")
    validator = jsonschema.Draft202012Validator(EPISODE_SCHEMAS[schema])
    errors = sorted(validator.iter_errors(record), key=lambda e: list(e.absolute_path))
    if errors:
        more = f" (+{len(errors) - 1} more)" if len(errors) > 1 else ""
        raise ValueError(f"episode record: {_message(errors[0])}{more}")


def validate_results(document: dict) -> None:
    """Check a results.json document (the current schema or an earlier one): the study layout
    with episode records of its version."""
    if not isinstance(document, dict):
        raise ValueError(f"results: expected a JSON object, got {type(document).__name__}")
    schema = document.get("schema")
    if schema not in EPISODE_SCHEMAS:
        raise ValueError(f"results.schema: expected {SCHEMA!r} (or earlier {list(EARLIER_SCHEMAS)}), got {schema!r}")
    for key, kind in (("complete", bool), ("trials", list), ("protocol", dict)):
        if not isinstance(document.get(key), kind):
            raise ValueError(f"results.{key}: expected {kind.__name__}, got {type(document.get(key)).__name__}")
    for index, record in enumerate(document["trials"]):
        try:
            validate_episode(record, schema)
        except ValueError as error:
            raise ValueError(f"results.trials[{index}]: {error}") from None


class Results:
    """The results.json document of one run directory, rewritten atomically after every episode."""

    def __init__(self, path, header: dict):
        self.path = pathlib.Path(path)
        self.data = {"schema": SCHEMA, **header, "complete": False, "trials": []}

    def add(self, record: dict) -> dict:
        validate_episode(record)
        self.data["trials"].append(record)
        self.save()
        return record

    def save(self) -> None:
        from vista.study.results import write_json

        write_json(self.path, self.data)


def read_episodes(path) -> list[dict]:
    """The episode records of a results.json file (validated)."""
    from vista.study.collect import read_document

    return read_document(path, validate_results)["trials"]


def _fmt(value, digits: int = 2, unit: str = "") -> str:
    return "n/a" if value is None else f"{value:.{digits}f}{unit}"


def episode_table(records: list[dict]) -> str:
    """A markdown table, one row per episode record."""
    from vista.study.tables import markdown_table

    rows = []
    for r in records:
        outcome = "success" if r["success"] else r["failure"]
        rows.append([r["method"], r["scene"]["name"], r["target"], r["query"], r["seed"], outcome, _fmt(r["ttr"], 1),
                     _fmt(100 * r["spl"], 1), _fmt(r["path_length"]), _fmt(r["shortest_path"]), r["collisions"],
                     sum(1 for d in r["detections"] if d["confirmed"] and not d["correct"]),
                     _fmt(r["real_time_factor"])])
    return markdown_table(["method", "scene", "target", "query", "seed", "outcome", "TTR s", "SPL %", "path m",
                           "shortest m", "collisions", "wrong confirmed", "real-time x"], rows)
