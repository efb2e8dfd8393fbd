"""The next-best-view experiment end to end on a tiny configuration (Hydra compose)."""

from __future__ import annotations

import copy
import json

import pytest
import torch
from hydra import compose, initialize_config_dir

from experiments import nbv
from tests.helpers import shared_data
from vista.metrics.lpips import LPIPSWeights

TINY = ["+preset=tiny", "device=cpu"]


def _compose(overrides: list[str]):
    with initialize_config_dir(config_dir=str(nbv.config_dir()), version_base=None):
        return compose("nbv", overrides=TINY + overrides, return_hydra_config=True)


def _numbers(trial: dict) -> dict:
    """A trial without its wall-clock times."""
    out = copy.deepcopy(trial)
    for ev in out["evaluations"]:
        ev.pop("selection_seconds")
        ev.pop("train_seconds")
    for rnd in out["rounds"]:
        rnd.pop("selection_seconds")
    return out


@pytest.fixture(scope="module")
def all_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("nbv")
    weights = root / "lpips.pth"
    torch.save(LPIPSWeights.random(seed=3).state_dict(), weights)
    out = root / "all"
    cfg = _compose(["method=all", f"lpips.backbone={weights}"])
    data = nbv.run(cfg, out)
    return cfg, out, data


def test_every_method_runs_and_results_pass_the_schema(all_run):
    cfg, out, data = all_run
    for name in ("config.yaml", "results.json", "results.md", "psnr.png", "run.rrd"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    on_disk = json.loads((out / "results.json").read_text())
    nbv.validate_results(on_disk)
    assert on_disk == json.loads(json.dumps(data))
    assert data["complete"] and [t["method"] for t in data["trials"]] == list(nbv.METHODS)
    k, rounds = cfg.protocol.views_per_round, cfg.protocol.rounds
    first = data["trials"][0]
    for trial in data["trials"]:
        assert trial["complete"] and trial["scene"] == "sim_default_0" and trial["seed"] == 0
        # Same seed: same initial views and identical evaluations before the first selection.
        assert trial["initial_views"] == first["initial_views"]
        assert [e for e in trial["evaluations"] if e["round"] == 0] == [e for e in first["evaluations"] if e["round"] == 0]
        chosen = [i for r in trial["rounds"] for i in r["selected"]]
        assert len(chosen) == k * rounds and len(set(chosen) | set(trial["initial_views"])) == cfg.protocol.initial_views + k * rounds
        last = trial["evaluations"][-1]
        assert last["num_views"] == cfg.protocol.initial_views + k * rounds
        assert last["iteration"] == (rounds + 1) * cfg.protocol.iterations
        assert isinstance(last["lpips"], float) and last["lpips"] >= 0  # LPIPS from the weight file
    table = (out / "results.md").read_text()
    assert all(f"| {m} |" in table for m in nbv.METHODS)


def test_recording_holds_selections_test_renders_and_gain_images(all_run):
    from vista.viz.readback import read_recording

    cfg, out, _ = all_run
    entities = read_recording(out / "run.rrd")
    for method in nbv.METHODS:
        for slot in range(cfg.protocol.views_per_round):
            assert f"world/nbv/{method}/selected_{slot}/rgb" in entities
    assert "world/nbv/vista/test_0/rgb" in entities and "metrics/fisherrf/psnr" in entities
    # VISTA's gain and Bayes' Rays' uncertainty are images; FisherRF's score is not.
    for method in ("vista", "bayesrays"):
        assert f"world/nbv/{method}/gain_{cfg.log.gain_images - 1}/rgb" in entities
    assert not any(name.startswith("world/nbv/fisherrf/gain") for name in entities)


def test_same_seed_gives_identical_selections_and_metrics(all_run, tmp_path):
    cfg, _, data = all_run
    # A separate one-method run (as one job of a sweep) reproduces the shared-run trial exactly.
    for method in ("fisherrf", "uniform"):
        single = nbv.run(_compose([f"method={method}", f"lpips.backbone={cfg.lpips.backbone}"]), tmp_path / method)
        expected = next(t for t in data["trials"] if t["method"] == method)
        assert _numbers(single["trials"][0]) == _numbers(expected)


def test_complete_results_are_skipped_and_incomplete_trials_rerun(all_run, tmp_path):
    cfg, out, data = all_run
    stamp = (out / "results.json").stat().st_mtime_ns
    again = nbv.run(cfg, out)
    assert (out / "results.json").stat().st_mtime_ns == stamp and again == json.loads((out / "results.json").read_text())
    # An interrupted run: the bayesrays trial is incomplete and the file as a whole too.
    partial = copy.deepcopy(json.loads((out / "results.json").read_text()))
    partial["complete"] = False
    broken = next(t for t in partial["trials"] if t["method"] == "bayesrays")
    broken["complete"] = False
    broken["evaluations"] = broken["evaluations"][:1]
    resumed_dir = tmp_path / "resume"
    resumed_dir.mkdir()
    (resumed_dir / "results.json").write_text(json.dumps(partial))
    resumed = nbv.run(cfg, resumed_dir)
    assert resumed["complete"]
    for old, new in zip(data["trials"], resumed["trials"]):
        assert old["method"] == new["method"]
        assert _numbers(old) == _numbers(new)
        if old["method"] != "bayesrays":
            assert old["rounds"] == new["rounds"]  # kept as they were, timings included


def test_changing_one_methods_parameters_reruns_that_method_alone(all_run, tmp_path, caplog):
    cfg, out, data = all_run
    for trial in data["trials"]:
        assert trial["scorer"] == nbv.scorer_key(cfg, trial["method"])
        ties = [r["top_score_ties"] for r in trial["rounds"]]
        assert all(isinstance(t, int) and 1 <= t <= cfg.data.pool_size for t in ties), (trial["method"], ties)
    again = tmp_path / "again"
    again.mkdir()
    (again / "results.json").write_text((out / "results.json").read_text())
    changed = _compose(["method=all", f"lpips.backbone={cfg.lpips.backbone}", "scorers.vista.tie_break=index"])
    with caplog.at_level("WARNING"):
        redone = nbv.run(changed, again)
    assert "rerunning ['vista']" in caplog.text
    for old, new in zip(data["trials"], redone["trials"]):
        if old["method"] == "vista":
            assert new["scorer"]["tie_break"] == "index" and old["scorer"]["tie_break"] == "random"
            assert new["rounds"] != old["rounds"] or _numbers(new) != _numbers(old)  # rerun, not copied
        else:
            assert new == old  # kept as it was, timings included


def test_results_written_with_every_scorer_in_the_protocol_still_resume(all_run, tmp_path):
    # The earlier layout (before per-method keys): cfg.scorers inside `protocol`, no trial `scorer`.
    cfg, out, data = all_run
    old = copy.deepcopy(data)
    old["protocol"]["scorers"] = {t["method"]: t.pop("scorer") for t in old["trials"]}
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "results.json").write_text(json.dumps(old))
    stamp = (legacy / "results.json").stat().st_mtime_ns
    assert nbv.run(cfg, legacy) == data  # every trial kept: nothing reran, nothing rewritten
    assert (legacy / "results.json").stat().st_mtime_ns == stamp


def test_bad_inputs_raise_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown method"):
        nbv.run(_compose(["method.names=[vista,foo]"]), tmp_path / "a")
    with pytest.raises(ValueError, match="unknown dataset 'foo'"):
        nbv.run(_compose(["dataset_kind=foo"]), tmp_path / "b")
    with pytest.raises(ValueError, match="the pool has 3 views but the protocol needs 4"):
        nbv.run(_compose(["method=random", "data.pool_size=3"]), tmp_path / "c")
    with pytest.raises(FileNotFoundError, match="does-not-exist"):
        nbv.run(_compose(["dataset=blender", f"path={tmp_path / 'does-not-exist'}"]), tmp_path / "d")
    with pytest.raises(ValueError, match="protocol.iterations"):
        nbv.run(_compose(["protocol.iterations=0"]), tmp_path / "e")
    with pytest.raises(ValueError, match="protocol.initial"):
        nbv.run(_compose(["protocol.initial=middle"]), tmp_path / "f")


def test_blender_dataset_runs_rgb_only(tmp_path):
    lego = shared_data("lego")
    data = nbv.run(_compose(["method=uniform", "dataset=blender", f"path={lego}", "protocol.initial=spread"]), tmp_path)
    nbv.validate_results(data)
    assert data["scene"] == "blender_lego"
    trial = data["trials"][0]
    assert trial["initial_names"][0].startswith("r_") and len(trial["rounds"][0]["selected"]) == 2
    assert trial["evaluations"][-1]["lpips"] is None and "not configured" in trial["evaluations"][-1]["lpips_reason"]


def test_schema_check_rejects_broken_documents(all_run):
    _, out, _ = all_run
    good = json.loads((out / "results.json").read_text())
    bad = copy.deepcopy(good)
    bad["trials"][0]["evaluations"][0]["lpips"] = None
    bad["trials"][0]["evaluations"][0]["lpips_reason"] = None
    with pytest.raises(ValueError, match="lpips is null without lpips_reason"):
        nbv.validate_results(bad)
    bad = copy.deepcopy(good)
    del bad["trials"][1]["evaluations"][0]["psnr"]
    with pytest.raises(ValueError, match=r"trials\[1\].evaluations\[0\]: missing 'psnr'"):
        nbv.validate_results(bad)
    bad = copy.deepcopy(good)
    bad["trials"][0]["method"] = "oracle"
    with pytest.raises(ValueError, match="unknown method 'oracle'"):
        nbv.validate_results(bad)
    bad = copy.deepcopy(good)
    bad["trials"][0]["evaluations"][1]["train_seconds"] = -1.0
    with pytest.raises(ValueError, match=r"evaluations\[1\].train_seconds: expected a non-negative"):
        nbv.validate_results(bad)
    # Files from before these fields existed still pass.
    for ev in good["trials"][0]["evaluations"]:
        del ev["train_seconds"], ev["num_gaussians"]
    nbv.validate_results(good)


def test_grow_from_depth_adds_gaussians_only_where_the_splat_is_transparent():
    from vista.sim.capture import candidate_poses, render_frames
    from vista.sim.render import intrinsics_from_fov
    from vista.sim.scene import make_scene
    from vista.splat.trainer import Trainer

    cfg = _compose(["method=random"])
    scene = make_scene("default", seed=0)
    K = intrinsics_from_fov(70.0, 32, 24)
    frames = render_frames(scene, K, candidate_poses(scene, 2, seed=0), 32, 24, device="cpu")
    trainer = Trainer(None, [frames[0]], {"init_stride": 4, "sh_degree": 0}, device="cpu", seed=0)
    before = len(trainer.model)
    alpha = trainer.model.render(frames[1].w2c, K, 32, 24).alpha
    step = cfg.splat.train.init_stride
    stride = torch.zeros(24, 32, dtype=torch.bool)
    stride[::step, ::step] = True
    expected = int((stride & (frames[1].depth > 0) & (alpha < 0.5)).sum())
    added = nbv.grow_from_depth(trainer, frames[1], cfg)
    assert added == expected and len(trainer.model) == before + added
    assert trainer.strategy_state.grad_sum.shape[0] == len(trainer.model)
    new = trainer.model.means.detach()[before:]
    # New means lie on the observed surface: their camera depth equals the measured depth.
    w2c = frames[1].w2c
    z = new @ w2c[:3, :3].T + w2c[:3, 3]
    u = (K[0, 0] * z[:, 0] / z[:, 2] + K[0, 2] - 0.5).round().long()
    v = (K[1, 1] * z[:, 1] / z[:, 2] + K[1, 2] - 0.5).round().long()
    torch.testing.assert_close(z[:, 2], frames[1].depth[v, u], rtol=1e-4, atol=1e-4)
    trainer.train(2)  # the optimizer and strategy accept the grown model


def test_greedy_batch_over_coverage_is_farthest_point_sampling():
    # Treating each pick as a training camera and rescoring, over the uniform-coverage score, is
    # exactly farthest-point sampling: the two implementations must agree.
    import numpy as np

    from vista.geometry import look_at
    from vista.score.base import CameraBatch, ScoringState
    from vista.score.simple import UniformScorer

    rng = np.random.default_rng(5)
    eyes, targets = rng.uniform(-3, 3, (14, 3)), rng.uniform(-1, 1, (14, 3))
    c2w = torch.stack([look_at(torch.tensor(e, dtype=torch.float32), torch.tensor(t, dtype=torch.float32)) for e, t in zip(eyes, targets)])
    K = torch.tensor([[20.0, 0, 8], [0, 20.0, 8], [0, 0, 1]])
    state = ScoringState(None, CameraBatch(c2w[:2], K, 16, 16))
    candidates = CameraBatch(c2w[2:], K, 16, 16)
    scorer = UniformScorer()
    assert nbv.GreedyBatch(scorer).select(state, candidates, 5) == scorer.select(state, candidates, 5)
    with pytest.raises(ValueError, match="k: asked for 13"):
        nbv.GreedyBatch(scorer).select(state, candidates, 13)
