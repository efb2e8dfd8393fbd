"""Log a VISTA-Plan (or any `vista.plan.Plan`) to a Rerun recording, in the 3D world view.

    with Recorder("run.rrd") as recorder:
        recorder.set_time(time=t, step=i)
        log_plan(recorder, plan, state)

Under entities.PLAN ("world/plan"): `top/classes` the flattened map as one point per cell on
the floor (occupied dark, unobserved blue-grey, free light grey, traversable free pale green),
`top/relevance` cells with semantic value (heat colours, scaled to the largest value),
`frontiers` the frontier cells (one colour per cluster) and `frontiers/centroids`, `gmm` the
2-sigma ellipse of every GMM component, `candidates` every candidate trajectory from the robot's
position coloured by score (viridis: low purple to high yellow), `chosen` the chosen trajectory
(thick, white) and `chosen/headings` arrows along its yaws. Whatever the plan lacks (a baseline
without GMM or map) is skipped. Everything is logged at the recorder's current time.
"""

from __future__ import annotations

import numpy as np

from vista.viz import entities
from vista.viz.recorder import Recorder

__all__ = ["PLAN_ENTITIES", "log_plan", "score_colors"]

PLAN_ENTITIES = {
    "classes": f"{entities.PLAN}/top/classes",
    "relevance": f"{entities.PLAN}/top/relevance",
    "frontiers": f"{entities.PLAN}/frontiers",
    "centroids": f"{entities.PLAN}/frontiers/centroids",
    "gmm": f"{entities.PLAN}/gmm",
    "candidates": f"{entities.PLAN}/candidates",
    "chosen": f"{entities.PLAN}/chosen",
    "headings": f"{entities.PLAN}/chosen/headings",
}
"""Entity paths of a logged plan (children of entities.PLAN)."""

_CLASS_COLORS = np.array([[90, 100, 140], [215, 215, 215], [45, 45, 45]], dtype=np.uint8)  # unobserved, free, occupied
_TRAVERSABLE = np.array([170, 225, 170], dtype=np.uint8)


def score_colors(scores) -> np.ndarray:
    """[T, 3] uint8 viridis colours of scores [T], min to max (all equal: the middle colour)."""
    from matplotlib import colormaps

    scores = np.asarray(scores, dtype=np.float64).reshape(-1)
    span = scores.max() - scores.min() if len(scores) else 0.0
    unit = (scores - scores.min()) / span if span > 0 else np.full(len(scores), 0.5)
    return (colormaps["viridis"](unit)[:, :3] * 255 + 0.5).astype(np.uint8)


def _ellipse(mean, cov, sigma: float = 2.0, points: int = 48) -> np.ndarray:
    values, vectors = np.linalg.eigh(cov)
    angle = np.linspace(0.0, 2 * np.pi, points + 1)
    circle = np.stack([np.cos(angle), np.sin(angle)], 1) * (sigma * np.sqrt(np.maximum(values, 0)))
    return mean + circle @ vectors.T


def log_plan(recorder: Recorder, plan, state, *, z: float = 0.02) -> None:
    """Log `plan` (a vista.plan.Plan) made from robot state [3] (x, y, psi); z: floor height of
    the 2D layers, metres (see the module docstring for the entities)."""
    import rerun as rr

    stream = recorder.stream
    state = np.asarray(state, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(state)):
        raise ValueError(f"state: contains NaN or infinite values ({state.tolist()})")
    top = plan.top
    if top is not None:
        centres = top.cell_centres().reshape(-1, 2)
        colors = _CLASS_COLORS[top.classes.reshape(-1)].copy()
        colors[top.traversable.reshape(-1)] = _TRAVERSABLE
        xyz = np.concatenate([centres, np.full((len(centres), 1), z)], 1).astype(np.float32)
        stream.log(PLAN_ENTITIES["classes"], rr.Points3D(xyz, colors=colors, radii=0.5 * top.cell_size))
        semantic = top.semantic.reshape(-1)
        hot = semantic > 0
        if hot.any():
            from matplotlib import colormaps

            heat = (colormaps["inferno"](semantic[hot] / semantic[hot].max())[:, :3] * 255 + 0.5).astype(np.uint8)
            lifted = xyz[hot] + np.float32([0.0, 0.0, 0.01])
            stream.log(PLAN_ENTITIES["relevance"], rr.Points3D(lifted, colors=heat, radii=0.5 * top.cell_size))
    front = plan.frontiers
    if front is not None and front.count:
        palette = np.array([[255, 140, 0], [0, 200, 255], [255, 60, 160], [120, 255, 60], [255, 230, 0]], np.uint8)
        xyz = np.concatenate([front.xy, np.full((front.count, 1), z + 0.02)], 1).astype(np.float32)
        cell = top.cell_size if top is not None else 0.1
        stream.log(PLAN_ENTITIES["frontiers"], rr.Points3D(xyz, colors=palette[front.labels % len(palette)],
                                                          radii=0.35 * cell))
        cxyz = np.concatenate([front.cluster_centroids, np.full((front.num_clusters, 1), z + 0.05)], 1)
        stream.log(PLAN_ENTITIES["centroids"], rr.Points3D(cxyz.astype(np.float32), radii=1.5 * cell,
                                                           colors=[255, 255, 255]))
    gmm = plan.gmm
    if gmm is not None and gmm.num_components:
        strips = [np.concatenate([_ellipse(m, c), np.full((49, 1), z + 0.04)], 1).astype(np.float32)
                  for m, c in zip(gmm.means, gmm.covariances)]  # a handful of components
        stream.log(PLAN_ENTITIES["gmm"], rr.LineStrips3D(strips, colors=[255, 80, 80], radii=0.015))
    cand = plan.candidates
    start = np.broadcast_to(np.array([state[0], state[1], plan.poses[0, 2]]), (cand.count, 1, 3))
    paths = np.concatenate([start, cand.poses[:, :, :3]], axis=1).astype(np.float32)
    stream.log(PLAN_ENTITIES["candidates"], rr.LineStrips3D(list(paths), colors=score_colors(cand.scores),
                                                            radii=0.008))
    chosen = np.concatenate([start[0], plan.poses[:, :3]]).astype(np.float32)
    stream.log(PLAN_ENTITIES["chosen"], rr.LineStrips3D([chosen], colors=[255, 255, 255], radii=0.025))
    yaw = plan.poses[:, 5]
    vectors = 0.3 * np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], 1)
    stream.log(PLAN_ENTITIES["headings"], rr.Arrows3D(origins=plan.poses[:, :3].astype(np.float32),
                                                      vectors=vectors.astype(np.float32), colors=[255, 255, 255]))
