"""The perception trace of a search: when the target first reached each stage between the camera
and the stopping rule, so an episode that never confirmed it shows where it was lost.

    trace = PerceptionTrace(scene.labels, "ladder", min_pixels=4)
    trace.frame(t, frame.labels)                  # every camera frame: the target's pixel count
    map_quality(voxel_map, truth, view_sectors)   # every replan: the target's voxels against the truth
    record["trace"] = trace.to_dict(replans, detections)
    events(record)                                # the events of any episode record (earlier schemas too)
    closest_miss(record)                          # why an episode with the target in its map never confirmed it

Events (simulated seconds; None when it never happened; `EVENTS` is their pipeline order):
- first_pixels: the first camera frame with at least `min_pixels` pixels of the target's class
  in the simulator's label image (label ids are per class, vista.sim.labels: every label whose
  name is the target's);
- first_voxels: the first replan with an occupied voxel on an instance (`target_voxels` > 0:
  centre within one voxel of an instance's footprint, above the floor's two voxel layers);
- first_detection: the first detection within the success radius of an instance (`correct`);
- confirmation: the first correct detection that was also confirmed (the TTR of a success; a
  replan that confirmed a wrong detection of higher relevance beside it ends the episode as a
  wrong detection, and the confirmation is still recorded).
Nothing forces this order: a correct detection is any cluster whose centroid lies within the
success radius, which may hold none of the target's voxels. Results written before the trace
(schema vista.explore/1) have every event but first_pixels, which `events` gives as None.

The closest miss (`closest_miss`) of an episode whose map held the target (first_voxels) but
which never confirmed it: "never detected" when no correct detection formed; otherwise, among
every correct detection of every replan, the one with the smallest sum of its rules' shortfalls
(vista.plan.rule_shortfalls: 0 passes, 1 is the least a detection can be; ties: the earliest),
and at it the failed rule with the largest shortfall (ties: vista.plan.CONFIRM_RULES order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from vista.config import to_config
from vista.plan.config import DetectConfig
from vista.plan.detect import CONFIRM_RULES, covered_sectors, failed_rules, rule_shortfalls

__all__ = ["EVENTS", "NEVER_DETECTED", "Miss", "PerceptionTrace", "closest_miss", "detect_config_of", "events",
           "map_quality", "target_label_ids"]

EVENTS = ("first_pixels", "first_voxels", "first_detection", "confirmation")
NEVER_DETECTED = "never detected"


def target_label_ids(labels, target: str) -> list[int]:
    """The label ids of class `target` in a vista.sim LabelTable (one per class; [] when absent)."""
    return [int(i) for i, label in labels.items() if label.name == target]


class PerceptionTrace:
    """The per-frame half of the trace (module docstring): the target's pixels in every frame."""

    def __init__(self, labels, target: str, *, min_pixels: int = 4):
        if isinstance(min_pixels, bool) or not isinstance(min_pixels, (int, np.integer)) or min_pixels < 1:
            raise ValueError(f"min_pixels: expected an int >= 1, got {min_pixels!r}")
        self.label_ids = target_label_ids(labels, target)
        self.min_pixels = int(min_pixels)
        self._ids = torch.tensor(self.label_ids, dtype=torch.int64)
        self.times: list[float] = []
        self.pixels: list[int] = []

    def frame(self, t: float, labels: torch.Tensor) -> int:
        """Count the target's pixels in a frame's label image [H, W] at time t; returns the count."""
        labels = torch.as_tensor(labels)
        if labels.ndim != 2:
            raise ValueError(f"labels: expected an [H, W] label image, got shape {list(labels.shape)}")
        count = int(torch.isin(labels.to(torch.int64), self._ids.to(labels.device)).sum()) if self.label_ids else 0
        self.times.append(float(t))
        self.pixels.append(count)
        return count

    def to_dict(self, replans: list[dict], detections: list[dict]) -> dict:
        """results.json's `trace`: min_pixels, label_ids, frames {time, target_pixels}, events."""
        frames = {"time": list(self.times), "target_pixels": list(self.pixels)}
        return {"min_pixels": self.min_pixels, "label_ids": list(self.label_ids), "frames": frames,
                "events": _events(frames, self.min_pixels, replans, detections)}


def _first(times) -> float | None:
    times = [float(t) for t in times]
    return min(times) if times else None


def _events(frames: dict | None, min_pixels: int, replans: list[dict], detections: list[dict]) -> dict:
    pixels = None
    if frames is not None:
        pixels = _first(t for t, n in zip(frames["time"], frames["target_pixels"]) if n >= min_pixels)
    return {"first_pixels": pixels,
            "first_voxels": _first(r["time"] for r in replans if r["target_voxels"] > 0),
            "first_detection": _first(d["time"] for d in detections if d["correct"]),
            "confirmation": _first(d["time"] for d in detections if d["correct"] and d["confirmed"])}


def events(record: dict) -> dict:
    """The EVENTS of an episode record (module docstring), recomputed from its frames, replans
    and detections; first_pixels is None for a record without a trace (an earlier schema)."""
    trace = record.get("trace")
    frames = trace["frames"] if trace else None
    return _events(frames, trace["min_pixels"] if trace else 1, record["replans"], record["detections"])


def map_quality(voxel_map, truth, view_sectors: int) -> dict:
    """Diagnostics of a map against the truth (reported, never shown to a planner): the target's
    occupied voxels (centre within one voxel of an instance's footprint, above the floor's two
    voxel layers), their mean and max relevance and the azimuth sectors their stored view
    directions cover (vista.plan.covered_sectors, detect_targets' rule), and the 99th percentile
    of the relevance of voxels farther than the success radius."""
    none = {"target_voxels": 0, "target_relevance": None, "target_max_relevance": None, "target_view_sectors": 0,
            "other_relevance_p99": None}
    if voxel_map.num_occupied == 0:
        return none
    centres = voxel_map.voxel_centers().cpu().numpy()
    relevance = voxel_map.relevance.cpu().numpy()
    distance = truth.distance(centres[:, :2])
    on = (distance <= voxel_map.voxel_size) & (centres[:, 2] > 1.5 * voxel_map.voxel_size)
    off = distance > truth.radius
    out = dict(none, other_relevance_p99=float(np.percentile(relevance[off], 99)) if off.any() else None)
    if on.any():
        masks = voxel_map.direction_masks()[torch.from_numpy(on).to(voxel_map.device)].cpu().numpy()
        sectors = covered_sectors(masks.any(axis=0), voxel_map.max_directions, int(view_sectors))
        out.update(target_voxels=int(on.sum()), target_relevance=float(relevance[on].mean()),
                   target_max_relevance=float(relevance[on].max()), target_view_sectors=int(sectors.sum()))
    return out


def detect_config_of(record: dict) -> DetectConfig:
    """The detection rule an episode record ran with (its config's `detect`)."""
    detect = record.get("config", {}).get("detect")
    if detect is None:
        raise ValueError(f"episode {record.get('method')!r} seed {record.get('seed')!r}: its config has no "
                         "'detect' rule")
    return to_config(DetectConfig, detect, "config.detect")


@dataclass(frozen=True)
class Miss:
    """Why an episode with the target in its map never confirmed it (module docstring).

    rule: NEVER_DETECTED or the failed rule of largest shortfall at the closest detection;
    failed: every rule that detection failed (CONFIRM_RULES order); detection: its record (None
    when never detected); shortfall: the sum of its rules' shortfalls.
    """

    rule: str
    failed: tuple[str, ...] = ()
    detection: dict | None = None
    shortfall: float | None = None


def closest_miss(record: dict, config: DetectConfig | None = None) -> Miss | None:
    """The closest miss of an episode record (module docstring); None unless the target was in
    its map and never confirmed. `config`: the detection rule (default: the record's)."""
    happened = events(record)
    if happened["first_voxels"] is None or happened["confirmation"] is not None:
        return None
    correct = [d for d in record["detections"] if d["correct"]]
    if not correct:
        return Miss(NEVER_DETECTED)
    config = config or detect_config_of(record)
    best, best_total, best_short = None, math.inf, None
    for detection in correct:  # detections of an episode, in time order: the first of equals wins
        short = rule_shortfalls(detection, config)
        total = sum(short.values())
        if total < best_total:
            best, best_total, best_short = detection, total, short
    failed = failed_rules(best, config)
    if not failed:
        raise ValueError(f"config: it confirms a detection the record has unconfirmed ({best})")
    rule = max(failed, key=lambda name: (best_short[name], -CONFIRM_RULES.index(name)))
    return Miss(rule, failed, best, float(best_total))
