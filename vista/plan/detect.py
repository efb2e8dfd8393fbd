"""Finding the target: every instance of the query in the VoxelMap, and the stopping rule.

    detections = detect_targets(voxel_map, threshold=0.5, observed=update.observed)  # list[Detection], best first
    done = any(confirmed(d, DetectConfig()) for d in detections)
    failed_rules(detections[0], DetectConfig())     # ("view_sectors",): the rules it fails, () if confirmed
    rule_shortfalls(detections[0], DetectConfig())  # {"relevance": 0.0, ..., "view_sectors": 0.33, "observed": 0.0}

The paper stops "when the stopping condition triggers" without defining it, and names telling
instances apart as a limitation. Here a detection is one connected cluster of occupied voxels
whose relevance exceeds `threshold` (26-connected: voxels sharing a face, an edge or a corner),
so two objects of the query's class a voxel apart are two detections, and every one above the
threshold is returned, not only the best.

Decisions:
- Each detection records centroid, box, voxel count, mean and max relevance and `view_bins`:
  the number of distinct azimuth sectors (`view_sectors` of 360 / view_sectors degrees) among
  the view directions VISTA-Map stored in the cluster's voxels (the direction bins of the
  training rays that ended there; a bin's direction points from the camera to the voxel, and
  the sector is that of the camera's side, -direction). Bins within 1e-3 of vertical have no
  azimuth and are not counted. One camera looking at an object fills one or two adjacent
  sectors (an object subtends a few degrees); being seen from several sides fills more.
- `observed_relevance`: with `observed` (per occupied voxel: sums and counts of the relevance
  the camera observed there, vista.online.observations), the cluster's observed relevance
  (its voxels' summed observed relevance over their summed observations; None without
  `observed` or when no observation fell in the cluster) and `observations` (that count).
- `confirmed`: mean relevance >= confirm_relevance, at least min_voxels voxels, at least
  min_view_bins sectors ("seen well", not one noisy glimpse), and observed relevance >=
  confirm_observed (the camera itself saw the query there: the field's relevance alone is
  interpolation; a detection without observations fails; confirm_observed None: no such test).
  The rules (CONFIRM_RULES: "relevance", "voxels", "view_sectors", "observed") live in one
  table that `failed_rules` reads and `confirmed` calls, so a reported failure and the stopping
  rule cannot disagree. A detection record without `observed_relevance` (results of studies
  made before the rule) is judged on the other rules. The height band
  (`z_range`) is not a rule of `confirmed`: it filters voxels before clustering, so no detection
  can fail it.
- `rule_shortfalls`: how far a detection is from passing each rule, in [0, 1]: 0 passes, 1 is
  the least a detection can be (relevance at `threshold`, one voxel, no view sector); linear in
  between ((required - value) / (required - least)). It ranks unconfirmed detections (the
  explore report's "closest" detection).
- Order: by mean relevance, then voxel count, descending (stable for equal keys: the cluster
  whose first voxel comes first in C order).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch
from scipy import ndimage

from vista.checks import as_tensor
from vista.map import directions as dirs
from vista.map.voxel_map import VoxelMap
from vista.plan.config import DetectConfig
from vista.plan.types import Detection

__all__ = ["CONFIRM_RULES", "confirmed", "covered_sectors", "detect_targets", "failed_rules", "rule_shortfalls",
           "view_sector_of_bins"]

# The stopping rule's tests, in the order reports list them.
CONFIRM_RULES = ("relevance", "voxels", "view_sectors", "observed")


def view_sector_of_bins(max_directions: int, sectors: int) -> np.ndarray:
    """[K] int64 azimuth sector of the camera side of every direction bin (-1: vertical bin)."""
    centres = dirs.bin_centers(dirs.bins_per_edge(max_directions))
    towards_camera = -centres
    horizontal = np.linalg.norm(towards_camera[:, :2], axis=1)
    azimuth = np.arctan2(towards_camera[:, 1], towards_camera[:, 0])  # [-pi, pi]
    sector = np.floor((azimuth + np.pi) / (2 * np.pi) * sectors).astype(np.int64) % sectors
    return np.where(horizontal > 1e-3, sector, -1)


def covered_sectors(bins: np.ndarray, max_directions: int, sectors: int) -> np.ndarray:
    """[..., sectors] bool: the azimuth sectors that direction-bin masks bins [..., K] cover (the
    camera side of every set bin, view_sector_of_bins; vertical bins cover none)."""
    bins = np.asarray(bins, dtype=bool)
    sector = view_sector_of_bins(max_directions, int(sectors))
    if bins.shape[-1] != len(sector):
        raise ValueError(f"bins: expected [..., {len(sector)}] direction-bin masks, got shape {list(bins.shape)}")
    valid = sector >= 0
    onehot = np.zeros((len(sector), int(sectors)), dtype=np.int64)
    onehot[np.flatnonzero(valid), sector[valid]] = 1
    return (bins.astype(np.int64) @ onehot) > 0


def detect_targets(voxel_map: VoxelMap, *, threshold: float = 0.5, view_sectors: int = 12,
                   z_range=None, observed=None) -> list[Detection]:
    """Every connected cluster of occupied voxels with relevance > threshold (module docstring).

    Args:
        voxel_map: the VoxelMap with the query's relevance set.
        threshold: relevance a voxel must exceed.
        view_sectors: azimuth sectors for `Detection.view_bins`.
        z_range: (low, high) metres: only voxels whose centre lies in it join detections (e.g.
            leave the floor's voxel layers out), or None for every voxel.
        observed: (sums [N], counts [N]) per occupied voxel (order of `occupied_indices`), the
            relevance the camera observed there (vista.online.MapUpdate.observed), or None.
    """
    if not np.isfinite(threshold):
        raise ValueError(f"threshold: expected a finite relevance, got {threshold!r}")
    if isinstance(view_sectors, bool) or not isinstance(view_sectors, (int, np.integer)) or view_sectors < 1:
        raise ValueError(f"view_sectors: expected an int >= 1, got {view_sectors!r}")
    relevance_t = voxel_map.relevance
    selected_t = relevance_t > threshold
    if z_range is not None:
        low, high = (float(v) for v in z_range)
        if not (np.isfinite(low) and np.isfinite(high) and low < high):
            raise ValueError(f"z_range: expected (low, high) with low < high, got {z_range!r}")
        z = voxel_map.voxel_centers()[:, 2]
        selected_t = selected_t & (z >= low) & (z <= high)
    if observed is not None:
        if not isinstance(observed, (tuple, list)) or len(observed) != 2:
            raise ValueError("observed: expected (sums [N], counts [N]) per occupied voxel or None")
        n = voxel_map.num_occupied
        observed_sums, observed_counts = (as_tensor(v, f"observed {name}", (n,), dtype=torch.float64,
                                                    device=voxel_map.device)
                                          for v, name in zip(observed, ("sums", "counts")))
    if not bool(selected_t.any()):
        return []
    indices = voxel_map.occupied_indices()[selected_t].cpu().numpy()
    relevance = relevance_t[selected_t].cpu().numpy().astype(np.float64)
    masks = voxel_map.direction_masks()[selected_t].cpu().numpy()
    grid = np.zeros(voxel_map.dims, dtype=bool)
    grid[indices[:, 0], indices[:, 1], indices[:, 2]] = True
    labels, count = ndimage.label(grid, structure=np.ones((3, 3, 3), dtype=bool))
    voxel_label = labels[indices[:, 0], indices[:, 1], indices[:, 2]] - 1  # [n] in 0..count-1
    size = np.bincount(voxel_label, minlength=count)
    s = voxel_map.voxel_size
    lower = np.asarray(voxel_map.lower, dtype=np.float64)
    centres = lower + (indices + 0.5) * s
    centroid = np.stack([np.bincount(voxel_label, weights=centres[:, a], minlength=count) for a in range(3)], 1)
    centroid /= size[:, None]
    mean_rel = np.bincount(voxel_label, weights=relevance, minlength=count) / size
    max_rel = np.full(count, -np.inf)
    np.maximum.at(max_rel, voxel_label, relevance)
    lo = np.full((count, 3), np.iinfo(np.int64).max)
    hi = np.full((count, 3), -1)
    np.minimum.at(lo, voxel_label, indices)
    np.maximum.at(hi, voxel_label, indices)
    order = np.argsort(voxel_label, kind="stable")
    starts = np.concatenate([[0], np.cumsum(size)[:-1]])
    cluster_bins = np.logical_or.reduceat(masks[order], starts, axis=0)  # [count, K]
    view_bins = covered_sectors(cluster_bins, voxel_map.max_directions, int(view_sectors)).sum(1)
    # Cluster numbers follow C order of the first voxel (scipy's labelling), the order of ties.
    observed_relevance = [None] * count
    observations = np.zeros(count)
    if observed is not None:
        sums = np.bincount(voxel_label, weights=observed_sums[selected_t].cpu().numpy(), minlength=count)
        observations = np.bincount(voxel_label, weights=observed_counts[selected_t].cpu().numpy(), minlength=count)
        observed_relevance = [float(a / b) if b > 0 else None for a, b in zip(sums, observations)]
    rank = np.lexsort((-size, -mean_rel))
    members = np.split(indices[order], np.cumsum(size)[:-1])
    return [
        Detection(centroid=centroid[c], lower=lower + lo[c] * s, upper=lower + (hi[c] + 1) * s,
                  voxel_count=int(size[c]), mean_relevance=float(mean_rel[c]), max_relevance=float(max_rel[c]),
                  view_bins=int(view_bins[c]), voxels=members[c].astype(np.int64),
                  observed_relevance=observed_relevance[c], observations=float(observations[c]))
        for c in rank.tolist()
    ]


def _rule_table(detection, config: DetectConfig) -> dict[str, tuple[float, float, float]]:
    """Per rule of CONFIRM_RULES that applies: (the detection's value, the value required, the
    least value a detection can have). `detection`: a Detection or its record (a mapping with
    mean_relevance, voxel_count, view_bins and, since the observed rule, observed_relevance, as
    results files hold it)."""
    if isinstance(detection, Mapping):
        values = (detection["mean_relevance"], detection["voxel_count"], detection["view_bins"])
        judge_observed = "observed_relevance" in detection
        observed = detection.get("observed_relevance")
    else:
        values = (detection.mean_relevance, detection.voxel_count, detection.view_bins)
        judge_observed, observed = True, detection.observed_relevance
    relevance, voxels, sectors = (float(v) for v in values)
    table = {"relevance": (relevance, float(config.confirm_relevance), float(config.threshold)),
             "voxels": (voxels, float(config.min_voxels), 1.0),
             "view_sectors": (sectors, float(config.min_view_bins), 0.0)}
    if config.confirm_observed is not None and judge_observed:
        table["observed"] = (0.0 if observed is None else float(observed), float(config.confirm_observed), 0.0)
    return table


def failed_rules(detection, config: DetectConfig | None = None) -> tuple[str, ...]:
    """The rules of CONFIRM_RULES that `detection` (a Detection or its record) fails, in that
    order; () when it is confirmed."""
    table = _rule_table(detection, config or DetectConfig())
    return tuple(name for name, (value, required, _) in table.items() if not value >= required)


def rule_shortfalls(detection, config: DetectConfig | None = None) -> dict[str, float]:
    """Per rule of CONFIRM_RULES, how far `detection` is from passing it, in [0, 1] (module
    docstring); > 0 exactly for the rules failed_rules names."""
    config = config or DetectConfig()
    failed = set(failed_rules(detection, config))
    out = {}
    for name, (value, required, least) in _rule_table(detection, config).items():
        if name not in failed:
            out[name] = 0.0
        elif required > least:
            out[name] = float(min(1.0, max((required - value) / (required - least), np.finfo(np.float64).tiny)))
        else:  # a value below the least a detection can have (a hand-made one): as far as can be
            out[name] = 1.0
    return out


def confirmed(detection: Detection, config: DetectConfig | None = None) -> bool:
    """The stopping rule: relevant enough, big enough and seen from enough sides (module docstring)."""
    return not failed_rules(detection, config)
