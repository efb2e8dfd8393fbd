"""The next-best-view study end to end on a tiny configuration (Hydra compose, CPU)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import torch

from tests.helpers import shared_data
from vista.metrics.lpips import LPIPSWeights
from vista.study.configs import compose as compose_config
from vista.study.nbv import SCHEMA, run, validate_results
from vista.study.nbv.methods import GreedyBatch
from vista.study.nbv.trial import grow_from_depth

TINY = ["+preset=tiny", "device=cpu"]
METHODS = ["vista", "fisherrf", "bayesrays", "random", "uniform"]


def _compose(overrides: list[str]):
    return compose_config("nbv", TINY + overrides)


def _numbers(trial: dict) -> dict:
    """A trial without its wall-clock times."""
    out = copy.deepcopy(trial)
    out.pop("warmup_seconds", None)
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
    cfg = _compose([f"lpips.backbone={weights}"])
    data = run(cfg, out)
    return cfg, out, data


def test_every_method_runs_and_results_pass_the_schema(all_run):
    cfg, out, data = all_run
    for name in ("config.yaml", "results.json", "results.md", "psnr.png", "run.rrd"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    on_disk = json.loads((out / "results.json").read_text())
    validate_results(on_disk)
    assert on_disk == json.loads(json.dumps(data))
    assert data["complete"] and [t["method"] for t in data["trials"]] == METHODS
    assert data["code"]["source"] and len(data["code"]["source"]) == 64
    k, rounds = cfg.protocol.views_per_round, cfg.protocol.rounds
    first = data["trials"][0]
    for trial in data["trials"]:
        assert trial["complete"] and trial["scene"] == "sim_default_0" and trial["seed"] == 0
        assert trial["params"]["_target_"] == f"vista.study.nbv.methods.{trial['method']}"
        # Same seed: same initial views and identical evaluations before the first selection.
        assert trial["initial_views"] == first["initial_views"]
        assert [e for e in trial["evaluations"] if e["round"] == 0] == [e for e in first["evaluations"] if e["round"] == 0]
        chosen = [i for r in trial["rounds"] for i in r["selected"]]
        assert len(chosen) == k * rounds and len(set(chosen) | set(trial["initial_views"])) == cfg.protocol.initial_views + k * rounds
        last = trial["evaluations"][-1]
        assert last["num_views"] == cfg.protocol.initial_views + k * rounds
        assert last["iteration"] == (rounds + 1) * cfg.protocol.iterations
        assert isinstance(last["lpips"], float) and last["lpips"] >= 0  # LPIPS from the weight file
        assert trial["warmup_seconds"] >= 0  # the untimed first call, recorded apart
    table = (out / "results.md").read_text()
    assert all(f"| {m} |" in table for m in METHODS) and "warm-up" in table


def test_recording_holds_selections_test_renders_and_gain_images(all_run):
    from vista.viz.readback import read_recording

    cfg, out, _ = all_run
    entities = read_recording(out / "run.rrd")
    for method in METHODS:
        for slot in range(cfg.protocol.views_per_round):
            assert f"world/nbv/{method}/selected_{slot}/rgb" in entities
    assert "world/nbv/vista/test_0/rgb" in entities and "metrics/fisherrf/psnr" in entities
    # VISTA's gain and Bayes' Rays' uncertainty are images; FisherRF's score is not.
    for method in ("vista", "bayesrays"):
        assert f"world/nbv/{method}/gain_{cfg.log.gain_images - 1}/rgb" in entities
    assert not any(name.startswith("world/nbv/fisherrf/gain") for name in entities)


def test_final_splats_are_written_as_ply_and_checkpoint_and_render_the_reported_psnr(all_run):
    from vista.metrics.image import psnr
    from vista.splat.model import GaussianModel
    from vista.study.nbv.views import load_views

    cfg, out, data = all_run
    views = load_views(cfg, "cpu")
    for trial in data["trials"]:
        assert trial["splat"] == {"ply": f"splat_{trial['method']}.ply", "checkpoint": f"splat_{trial['method']}.pt"}
        ply = GaussianModel.load_ply(out / trial["splat"]["ply"], device="cpu")
        checkpoint = GaussianModel.load(out / trial["splat"]["checkpoint"], device="cpu")
        assert len(ply) == len(checkpoint) == trial["evaluations"][-1]["num_gaussians"]
        for name in ("means", "quats", "log_scales", "opacity_logits", "sh0", "shN"):
            torch.testing.assert_close(getattr(ply, name).detach(), getattr(checkpoint, name).detach(), rtol=0, atol=0)
        # The checkpoint is the evaluated splat: its test renders give the final PSNR.
        with torch.no_grad():
            values = [float(psnr(checkpoint.render(f.camera).rgb.clamp(0, 1), f.rgb)) for f in views.test]
        assert float(np.mean(values)) == pytest.approx(trial["evaluations"][-1]["psnr"], abs=1e-4)


def test_same_seed_gives_identical_selections_and_metrics(all_run, tmp_path):
    cfg, _, data = all_run
    # A separate one-method run (as one job of a sweep) reproduces the shared-run trial exactly.
    for method in ("fisherrf", "uniform"):
        single = run(_compose([f"method=[{method}]", f"lpips.backbone={cfg.lpips.backbone}"]), tmp_path / method)
        expected = next(t for t in data["trials"] if t["method"] == method)
        single_trial = dict(single["trials"][0], splat=None)
        assert _numbers(single_trial) == _numbers(dict(expected, splat=None))


def test_random_picks_are_its_own_stream_untouched_by_the_warm_up(all_run):
    # Reference: RandomScorer over the remaining pool with the generator [seed, 7919], drawn
    # directly (no warm-up): the study's warm-up works on a copy and must not use up draws.
    from vista.score.base import top_k

    cfg, _, data = all_run
    trial = next(t for t in data["trials"] if t["method"] == "random")
    rng = np.random.default_rng([0, 7919])
    remaining = [i for i in range(cfg.data.pool_size) if i not in trial["initial_views"]]
    local = top_k(torch.as_tensor(rng.random(len(remaining))), cfg.protocol.views_per_round)
    assert trial["rounds"][0]["selected"] == [remaining[i] for i in local]


def test_complete_results_are_skipped_and_incomplete_trials_rerun(all_run, tmp_path):
    cfg, out, data = all_run
    stamp = (out / "results.json").stat().st_mtime_ns
    again = run(cfg, out)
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
    resumed = run(cfg, resumed_dir)
    assert resumed["complete"]
    for old, new in zip(data["trials"], resumed["trials"]):
        assert old["method"] == new["method"]
        assert _numbers(old) == _numbers(new)
        if old["method"] != "bayesrays":
            assert old["rounds"] == new["rounds"]  # kept as they were, timings included


def test_changing_one_methods_parameters_reruns_that_method_alone(all_run, tmp_path, caplog):
    cfg, out, data = all_run
    for trial in data["trials"]:
        ties = [r["top_score_ties"] for r in trial["rounds"]]
        assert all(isinstance(t, int) and 1 <= t <= cfg.data.pool_size for t in ties), (trial["method"], ties)
    again = tmp_path / "again"
    again.mkdir()
    (again / "results.json").write_text((out / "results.json").read_text())
    changed = _compose([f"lpips.backbone={cfg.lpips.backbone}", "method.vista.tie_break=index"])
    with caplog.at_level("WARNING"):
        redone = run(changed, again)
    assert "'vista': 'its parameters changed'" in caplog.text
    for old, new in zip(data["trials"], redone["trials"]):
        if old["method"] == "vista":
            assert new["params"]["tie_break"] == "index" and old["params"]["tie_break"] == "random"
            assert new["warmup_seconds"] != old["warmup_seconds"]  # rerun, not copied
        else:
            assert new == old  # kept as it was, timings included


def test_a_code_change_reruns_finished_trials_unless_ignore_code(tmp_path, monkeypatch, caplog):
    from vista.study.nbv import study

    cfg = _compose(["method=[random]", "log.rerun=false", "log.splat=false"])
    first = run(cfg, tmp_path)
    real = dict(first["code"])
    monkeypatch.setattr(study, "code_version", lambda: dict(real, commit="f" * 40, source="0" * 64))
    kept = run(_compose(["method=[random]", "log.rerun=false", "log.splat=false", "resume.ignore_code=true"]), tmp_path)
    assert kept["trials"] == first["trials"] and kept["code"] == real  # nothing reran, file untouched
    with caplog.at_level("WARNING"):
        rerun = run(cfg, tmp_path)
    assert "the code changed" in caplog.text
    assert rerun["code"]["source"] == "0" * 64 and rerun["trials"][0]["warmup_seconds"] != first["trials"][0]["warmup_seconds"]
    assert _numbers(rerun["trials"][0]) == _numbers(first["trials"][0])  # same code path, same numbers on the CPU


def test_legacy_results_are_read_and_rerun(all_run, tmp_path, caplog):
    # The layout before code versions (schema vista.nbv/1: parameters under "scorer", no "code").
    cfg, out, data = all_run
    old = copy.deepcopy(data)
    old["schema"] = "vista.nbv/1"
    del old["code"]
    for t in old["trials"]:
        t["scorer"] = t.pop("params")
        for key in ("warmup_seconds", "init_points", "splat"):
            t.pop(key)
    validate_results(old)  # legacy documents pass the check
    legacy = tmp_path / "legacy"
    legacy.mkdir()
    (legacy / "results.json").write_text(json.dumps(old))
    with caplog.at_level("WARNING"):
        again = run(_compose(["method=[uniform]", f"lpips.backbone={cfg.lpips.backbone}", "log.rerun=false"]), legacy)
    assert "legacy results" in caplog.text and again["schema"] == SCHEMA
    assert _numbers(dict(again["trials"][0], splat=None)) == _numbers(dict(data["trials"][4], splat=None))


def test_bad_inputs_raise_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="dataset.kind: expected one of"):
        run(_compose(["dataset.kind=foo"]), tmp_path / "b")
    with pytest.raises(ValueError, match="the pool has 3 views but the protocol needs 4"):
        run(_compose(["method=[random]", "data.pool_size=3"]), tmp_path / "c")
    with pytest.raises(FileNotFoundError, match="does-not-exist"):
        run(_compose(["dataset=blender", f"dataset.path={tmp_path / 'does-not-exist'}"]), tmp_path / "d")
    with pytest.raises(ValueError, match="protocol.iterations"):
        run(_compose(["protocol.iterations=0"]), tmp_path / "e")
    with pytest.raises(ValueError, match="protocol.initial"):
        run(_compose(["protocol.initial=middle"]), tmp_path / "f")
    with pytest.raises(ValueError, match="method.vista: could not build"):
        run(_compose(["method=[vista]", "method.vista.tie_break=sideways"]), tmp_path / "g")


def test_unknown_method_names_the_group(tmp_path):
    from hydra.errors import MissingConfigException

    with pytest.raises(MissingConfigException, match="unknown_method"):
        _compose(["method=[vista,unknown_method]"])


def test_blender_dataset_runs_rgb_only(tmp_path):
    lego = shared_data("lego")
    data = run(_compose(["method=[uniform]", "dataset=blender", f"dataset.path={lego}", "protocol.initial=spread"]), tmp_path)
    validate_results(data)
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
        validate_results(bad)
    bad = copy.deepcopy(good)
    del bad["trials"][1]["evaluations"][0]["psnr"]
    with pytest.raises(ValueError, match=r"trials\[1\].evaluations\[0\]: missing 'psnr'"):
        validate_results(bad)
    bad = copy.deepcopy(good)
    del bad["code"]
    with pytest.raises(ValueError, match="missing 'code'"):
        validate_results(bad)
    bad = copy.deepcopy(good)
    bad["schema"] = "vista.nbv/9"
    with pytest.raises(ValueError, match="results.schema"):
        validate_results(bad)
    bad = copy.deepcopy(good)
    bad["trials"][0]["evaluations"][1]["train_seconds"] = -1.0
    with pytest.raises(ValueError, match=r"evaluations\[1\].train_seconds: expected a non-negative"):
        validate_results(bad)
    bad = copy.deepcopy(good)
    del bad["trials"][2]["rounds"][0]["coverage"]
    with pytest.raises(ValueError, match=r"trials\[2\].rounds\[0\]: missing 'coverage'"):
        validate_results(bad)
    bad = copy.deepcopy(good)
    cov = bad["trials"][0]["rounds"][0]["coverage"]
    cov["covered_pixels"] = cov["unobserved_pixels"] + 1
    with pytest.raises(ValueError, match="covered_pixels <= unobserved_pixels"):
        validate_results(bad)
    bad = copy.deepcopy(good)
    bad["trials"][0]["rounds"][0]["coverage"]["unobserved_share"] = 0.5 + bad["trials"][0]["rounds"][0]["coverage"]["unobserved_share"]
    with pytest.raises(ValueError, match="unobserved_share: expected"):
        validate_results(bad)
    # Files from before the coverage record (vista.nbv/2) pass without it.
    earlier = copy.deepcopy(good)
    earlier["schema"] = "vista.nbv/2"
    for t in earlier["trials"]:
        for rnd in t["rounds"]:
            del rnd["coverage"]
    validate_results(earlier)
    # Legacy files from before these fields existed still pass.
    good["schema"] = "vista.nbv/1"
    for ev in good["trials"][0]["evaluations"]:
        del ev["train_seconds"], ev["num_gaussians"]
    validate_results(good)


def test_grow_from_depth_adds_gaussians_only_where_the_splat_is_transparent():
    from vista.sim.capture import candidate_poses, render_frames
    from vista.cameras import Cameras
    from vista.geometry import intrinsics_from_fov
    from vista.sim.scene import make_scene
    from vista.splat.trainer import Trainer

    cfg = _compose(["method=[random]"])
    scene = make_scene("default", seed=0)
    K = intrinsics_from_fov(70.0, 32, 24)
    frames = render_frames(scene, Cameras(K, candidate_poses(scene, 2, seed=0), 32, 24), device="cpu")
    trainer = Trainer(None, [frames[0]], {"init_stride": 4, "sh_degree": 0}, device="cpu", seed=0)
    before = len(trainer.model)
    alpha = trainer.model.render(frames[1].camera).alpha
    step = cfg.splat.train.init_stride
    stride = torch.zeros(24, 32, dtype=torch.bool)
    stride[::step, ::step] = True
    expected = int((stride & (frames[1].depth > 0) & (alpha < 0.5)).sum())
    added = grow_from_depth(trainer, frames[1], cfg)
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
    from vista.geometry import look_at
    from vista.cameras import Cameras
    from vista.score.base import ScoringState
    from vista.score.simple import UniformScorer

    rng = np.random.default_rng(5)
    eyes, targets = rng.uniform(-3, 3, (14, 3)), rng.uniform(-1, 1, (14, 3))
    c2w = torch.stack([look_at(torch.tensor(e, dtype=torch.float32), torch.tensor(t, dtype=torch.float32)) for e, t in zip(eyes, targets)])
    K = torch.tensor([[20.0, 0, 8], [0, 20.0, 8], [0, 0, 1]])
    state = ScoringState(None, Cameras(K, c2w[:2], 16, 16))
    candidates = Cameras(K, c2w[2:], 16, 16)
    scorer = UniformScorer()
    assert GreedyBatch(scorer).select(state, candidates, 5) == scorer.select(state, candidates, 5)
    with pytest.raises(ValueError, match="k: asked for 13"):
        GreedyBatch(scorer).select(state, candidates, 13)
