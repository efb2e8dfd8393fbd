"""log_plan writes the plan's layers to a Rerun recording; read back and compare values."""

from __future__ import annotations

import numpy as np

from tests.plan_helpers import room, vista_plan
from vista.viz import Recorder, read_recording
from vista.viz.plan import PLAN_ENTITIES, log_plan, score_colors


def test_log_plan_round_trip(tmp_path):
    plan = vista_plan(room())
    state = np.array([0.6, 1.4, 0.0])
    path = tmp_path / "plan.rrd"
    with Recorder(path) as recorder:
        recorder.set_time(time=3.0, step=2)
        log_plan(recorder, plan, state)
    rec = read_recording(path)
    for name in ("classes", "frontiers", "centroids", "gmm", "candidates", "chosen", "headings"):
        assert PLAN_ENTITIES[name] in rec, name
    assert PLAN_ENTITIES["relevance"] not in rec  # nothing relevant in the room
    classes = rec[PLAN_ENTITIES["classes"]]
    assert len(classes["Points3D:positions"][0]) == plan.top.classes.size
    strips = rec[PLAN_ENTITIES["candidates"]]["LineStrips3D:strips"][0]
    assert len(strips) == plan.candidates.count
    np.testing.assert_allclose(np.asarray(strips[plan.best])[1:, :2], plan.candidates.xy[plan.best], atol=1e-6)
    np.testing.assert_allclose(np.asarray(strips[0])[0, :2], state[:2], atol=1e-6)
    colours = np.asarray(rec[PLAN_ENTITIES["candidates"]]["LineStrips3D:colors"][0], dtype=np.uint64)
    expected = score_colors(plan.candidates.scores).astype(np.uint64)
    packed = (expected[:, 0] << 24) | (expected[:, 1] << 16) | (expected[:, 2] << 8) | 255
    np.testing.assert_array_equal(colours, packed)
    ellipses = rec[PLAN_ENTITIES["gmm"]]["LineStrips3D:strips"][0]
    assert len(ellipses) == plan.gmm.num_components
    # A 2-sigma ellipse: every point at Mahalanobis distance 2 from its component's mean.
    for strip, mean, cov in zip(ellipses, plan.gmm.means, plan.gmm.covariances):
        d = np.asarray(strip)[:, :2] - mean
        np.testing.assert_allclose(np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov), d), 4.0, rtol=1e-4)
    assert rec[PLAN_ENTITIES["chosen"]]["step"] == [2]


def test_score_colors_span_viridis():
    colours = score_colors([0.0, 1.0, 0.5])
    np.testing.assert_array_equal(colours[0], [68, 1, 84])  # viridis(0)
    np.testing.assert_array_equal(colours[1], [253, 231, 37])  # viridis(1)
    assert (score_colors([2.0, 2.0]) == score_colors([0.5])).all()


def test_relevance_layer_holds_the_relevant_cells(tmp_path):
    vmap = room()
    centres = vmap.voxel_centers().cpu().numpy()
    pillar = np.all((centres[:, :2] > [0.9, 1.2]) & (centres[:, :2] < [1.2, 1.6]), axis=1)
    vmap.set_relevance(np.where(pillar, 0.8, 0.0).astype(np.float32))
    plan = vista_plan(vmap)
    with Recorder(tmp_path / "plan.rrd") as recorder:
        log_plan(recorder, plan, np.array([0.6, 1.4, 0.0]))
    layer = read_recording(tmp_path / "plan.rrd")[PLAN_ENTITIES["relevance"]]
    xy = np.asarray(layer["Points3D:positions"][0])[:, :2]
    expected = plan.top.cell_centres()[plan.top.semantic > 0]
    assert len(expected) == 12  # the pillar's 3 x 4 columns
    np.testing.assert_allclose(np.sort(xy, axis=0), np.sort(expected, axis=0), atol=1e-6)
