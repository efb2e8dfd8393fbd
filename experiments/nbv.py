"""Next-best-view study (paper Sec. V-A): VISTA's gain against FisherRF, Bayes' Rays, random, uniform.

    python -m experiments.nbv                                   # default: sim scene, all methods
    python -m experiments.nbv dataset=blender path=../shared/data/lego
    python -m experiments.nbv dataset=nerfstudio path=../shared/data/fox
    python -m experiments.nbv -m method=vista,fisherrf,bayesrays,random,uniform seed=0,1,2
    python -m experiments.nbv -m seed=0,1,2 scene=default,easy,hard   # all methods per job
    python -m experiments.nbv +preset=paper                     # paper-sized protocol (GPU)
    python -m experiments.report outputs/nbv/sweep              # mean +- std over seeds

Sweeps run through the joblib launcher (`hydra.launcher.n_jobs`, default all cores); jobs that
share one GPU also share its time, so quote selection times from `hydra.launcher.n_jobs=1` runs
or from benchmarks/bench_selection.py.

Protocol (configs/nbv.yaml `protocol`): the same seed gives every method the same initial views,
the same initial splat and the same training noise (frame order, initialisation): methods differ
only by the views they choose. Initial views -> T iterations -> each method selects k views from
the remaining pool -> T more iterations -> ... for R rounds; PSNR / SSIM / LPIPS on fixed test
views every E iterations and at the end of every phase; the wall time of each selection. Each
evaluation also records the trial's training wall time so far (`train_seconds`, device
synchronised; a trial continuing from the shared initial phase counts that phase once) and the
number of Gaussians.

Outputs in the Hydra run directory: config.yaml, results.json, results.md, psnr.png, run.rrd.

Decisions:
- One results.json per run directory holds one trial per method ({scene, method, seed, scorer,
  initial_views, evaluations[], rounds[], complete}); it is rewritten atomically (temp file +
  os.replace) after every evaluation, so an interrupted run keeps what it finished. A rerun in
  the same directory keeps every complete trial whose shared protocol (`protocol`: data,
  protocol, splat, ...) and own parameters (`scorer`: cfg.scorers.<method>) match, and runs the
  others from the start (`force=true` reruns all): changing one method's parameters reruns that
  method alone. On the CPU the run is deterministic for a seed, so a resumed trial reproduces the
  numbers it lost; on CUDA the backward's float atomics make a retrained initial phase agree
  with the first one only to rounding, which grows over training.
- With several methods in one process (`method=all`, the default) the initial training phase,
  identical for all of them, runs once and each method continues from a deep copy of that
  trainer (`protocol.share_initial`); a sweep (one method per job) trains it in every job.
- Selection time covers everything a method computes to choose (its map or Fisher / Hessian
  passes over the training views plus the candidates), with the device synchronised before the
  clock stops.
- Candidate pool: the dataset's training split (blender: train, nerfstudio: every frame but
  every 8th, sim: `data.pool_size` generated candidate poses); test views: the test split (or
  `data.test_size` simulated poses), at most `data.max_test`, evenly spaced.
- Growth: a selected view that carries depth (the simulator's, or an RGB-D folder's with
  `data.use_depth`) also adds Gaussians where the
  current splat does not cover it (`grow_from_depth`, SplaTAM's alpha < 0.5 rule), as the
  depth-initialised splat of the initial views has nothing where they never looked and the
  short default runs do not densify; RGB-only datasets (lego, fox) start from random
  points and rely on Inria densification (`+preset=paper`). Growth is deterministic, so it
  does not break "same seed, same training noise".
- VISTA's grid on simulated scenes spans the scene's box (`scorers.vista.scene_bounds`), as a
  robot's map does; rays that leave the grid gain 0, so a grid fitted to the splat's bounding
  box would score looking at never-seen parts of a room as worthless. Real datasets have no
  known box and use the splat's bounding box (padded), as the authors' object-centric setting.
- VISTA's point cloud keeps the Gaussians with opacity >= `scorers.vista.min_opacity` (0.3).
  With every Gaussian, an RGB-only splat's random initialisation (points in a box, opacity 0.1,
  untouched wherever no training view looks) fills the grid with occupied voxels that no
  training ray reached: on lego after 4 views, 77 of 100 candidates gained exactly 1 and top-k
  fell back to pool order. The authors' splats start from SfM points
  and have no such junk. On the simulated default scene (depth initialisation) the threshold
  changes little (3 seeds: PSNR 23.75 +- 1.14 against 23.48 +- 1.10 with every point). While
  no Gaussian passes (very short runs), the map holds only free and unobserved space.
- VISTA's equal gains break in a seeded random order (`scorers.vista.tie_break: random`). G_I
  is 1 for every ray that meets an unobserved voxel first, so a candidate whose camera sits in
  unobserved space (any simulated candidate in a part of the room no training ray crossed) or
  sees nothing but unobserved space scores exactly 1. In the paper-sized H100 sweep with the
  lowest-index rule, 4 initial views and a 128^3 grid, most candidates tied at 1 in the first
  rounds and top-k returned pool order: neighbouring frames (sim easy, seed 0: [0, 1, 2, 3],
  then [5, 7, 8, 11]). The paper does not say how ties break; a neutral order is the honest
  reading. Each round's results record how many candidates shared the best score
  (`rounds[].top_score_ties`, of the first pick; null for a scorer that keeps no scores).
- Images logged to run.rrd: the selected cameras with their images, test renders at the end of
  every phase, and the gain image (VISTA) / uncertainty image (Bayes' Rays) of a few candidates
  per round, for the methods that define an image.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import logging
import math
import os
import pathlib
import sys
import time

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger("experiments.nbv")

METHODS = ("vista", "fisherrf", "bayesrays", "random", "uniform")
DATASETS = ("sim", "blender", "nerfstudio")
SCHEMA = "vista.nbv/1"


# ------------------------------------------------------------------------------------ config


def _tag(kind, scene=None, path=None, dataset_path=None, scene_seed=0) -> str:
    """Directory tag of a trial: sim_<scene>_<scene seed> or <kind>_<data folder name>."""
    if str(kind) == "sim":
        return f"sim_{scene}_{scene_seed}"
    folder = path if path not in (None, "None", "null", "") else dataset_path
    return f"{kind}_{pathlib.Path(str(folder)).name}" if folder not in (None, "None", "null", "") else str(kind)


if not OmegaConf.has_resolver("vista_tag"):
    OmegaConf.register_new_resolver("vista_tag", _tag)


def config_dir() -> pathlib.Path:
    return pathlib.Path(__file__).resolve().parents[1] / "configs"


def protocol_key(cfg: DictConfig) -> dict:
    """The parts of the config that every method's numbers depend on (compared when resuming);
    each method's own parameters are its trial's `scorer_key`."""
    keys = ("seed", "path", "scene", "data", "protocol", "splat", "dataset", "lpips")
    out = {k: OmegaConf.to_container(cfg[k], resolve=True) if OmegaConf.is_config(cfg[k]) else cfg[k] for k in keys if k in cfg}
    out["dataset_kind"] = dataset_kind(cfg)
    return json.loads(json.dumps(out))


def scorer_key(cfg: DictConfig, name: str) -> dict:
    """Method `name`'s parameters (cfg.scorers.<name>) as stored in its trial."""
    node = cfg.scorers.get(name)
    return json.loads(json.dumps(OmegaConf.to_container(node, resolve=True) if node is not None else {}))


def dataset_kind(cfg: DictConfig) -> str:
    """"sim", "blender" or "nerfstudio": the `dataset` group's choice (or `dataset_kind` when set)."""
    kind = cfg.get("dataset_kind")
    if kind in (None, ""):
        choices = None
        if "hydra" in cfg:
            choices = cfg.hydra.runtime.choices
        else:
            from hydra.core.hydra_config import HydraConfig

            if HydraConfig.initialized():
                choices = HydraConfig.get().runtime.choices
        kind = None if choices is None else choices.get("dataset")
    if kind not in DATASETS:
        raise ValueError(f"dataset: unknown dataset {kind!r}; expected one of {list(DATASETS)} (or set dataset_kind)")
    return str(kind)


def method_names(cfg: DictConfig) -> list[str]:
    names = list(cfg.method.names)
    unknown = [n for n in names if n not in METHODS]
    if unknown or not names:
        raise ValueError(f"method: unknown method(s) {unknown}; expected some of {list(METHODS)} (or 'all')")
    return names


def validate(cfg: DictConfig) -> None:
    """Raise ValueError / FileNotFoundError for a config that cannot run (before any work)."""
    method_names(cfg)
    kind = dataset_kind(cfg)
    p = cfg.protocol
    for key in ("initial_views", "iterations", "rounds", "views_per_round", "eval_every"):
        value = p[key]
        minimum = 0 if key == "rounds" else 1
        if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
            raise ValueError(f"protocol.{key}: expected an integer >= {minimum}, got {value!r}")
    if p.initial not in ("random", "spread", "first"):
        raise ValueError(f"protocol.initial: expected 'random', 'spread' or 'first', got {p.initial!r}")
    if kind != "sim":
        path = dataset_path(cfg)
        if path is None:
            raise ValueError(f"path: dataset={kind} needs path=<folder> (e.g. ../shared/data/{'lego' if kind == 'blender' else 'fox'})")
        if not pathlib.Path(path).exists():
            raise FileNotFoundError(f"path: data folder {str(path)!r} does not exist")


def dataset_path(cfg: DictConfig):
    path = cfg.get("path") or cfg.dataset.get("path")
    return None if path in (None, "", "None") else str(path)


# ------------------------------------------------------------------------------------ data


@dataclasses.dataclass
class Views:
    """The candidate pool and the fixed test views of one scene (PosedFrames, CPU tensors)."""

    scene: str
    pool: list
    test: list
    bounds: tuple | None = None  # ([3], [3]) world box of a simulated scene, else None


def _evenly(items: list, count) -> list:
    if count is None or count >= len(items):
        return list(items)
    index = np.linspace(0, len(items) - 1, int(count)).round().astype(int)
    return [items[i] for i in index]


def load_views(cfg: DictConfig, device: str) -> Views:
    """Pool and test frames for the configured dataset (see the module docstring)."""
    kind = dataset_kind(cfg)
    if kind == "sim":
        return _sim_views(cfg, device)
    from vista.data.datasets import load_dataset, with_depth

    d = cfg.data
    path = dataset_path(cfg)
    downscale = int(d.downscale if d.downscale is not None else cfg.dataset.get("downscale", 1))
    background = tuple(cfg.dataset.get("background") or (1.0, 1.0, 1.0))
    pool = load_dataset(path, split="train", downscale=downscale, background=background)
    test = load_dataset(path, split="test", downscale=downscale, background=background)
    # An RGB-D folder trains as the simulated scenes do (data.use_depth); test views are RGB only.
    pool = with_depth(pool, d.use_depth, name=f"{path} (pool)")
    test = with_depth(test, False)
    return Views(_tag(kind, None, path), _evenly(pool, d.max_pool), _evenly(test, d.max_test))


def _sim_views(cfg: DictConfig, device: str) -> Views:
    from vista.sim.capture import candidate_poses, render_frames, test_poses
    from vista.sim.render import intrinsics_from_fov
    from vista.sim.scene import make_scene

    d = cfg.data
    scene_name = str(cfg.scene.name)
    layout = OmegaConf.to_container(cfg.scene.get("layout") or {}, resolve=True)
    scene_seed = int(d.scene_seed)
    scene = make_scene(scene_name, seed=scene_seed, **layout)
    K = intrinsics_from_fov(float(d.fov_deg), int(d.width), int(d.height))
    # The pool and the test set belong to the scene (scene_seed), not to the trial's seed: every
    # seed of a sweep draws its initial views from the same pool and is scored on the same views.
    pool_c2w = candidate_poses(scene, int(d.pool_size), seed=scene_seed)
    test_c2w = test_poses(scene, int(d.test_size), seed=scene_seed)
    pool = render_frames(scene, K, pool_c2w, int(d.width), int(d.height), device=device, prefix="pool")
    test = render_frames(scene, K, test_c2w, int(d.width), int(d.height), device=device, prefix="test")
    if not d.use_depth:
        pool = [dataclasses.replace(f, depth=None) for f in pool]
    test = [dataclasses.replace(f, depth=None) for f in test]
    lower, upper = scene.bounds
    bounds = (lower.double().cpu().numpy(), upper.double().cpu().numpy())
    return Views(f"sim_{scene_name}_{scene_seed}", list(pool), _evenly(list(test), d.max_test), bounds)


def initial_indices(cfg: DictConfig, pool: list, seed: int) -> list[int]:
    """The initial training views (pool indices), identical for every method of a seed."""
    count = int(cfg.protocol.initial_views)
    needed = count + int(cfg.protocol.rounds) * int(cfg.protocol.views_per_round)
    if needed > len(pool):
        raise ValueError(
            f"data: the pool has {len(pool)} views but the protocol needs {needed} "
            f"(initial_views={count} + rounds x views_per_round); enlarge the pool or shrink the protocol"
        )
    mode = cfg.protocol.initial
    if mode == "first":
        return list(range(count))
    if mode == "random":
        return sorted(np.random.default_rng(seed).choice(len(pool), size=count, replace=False).tolist())
    from vista.score.base import CameraBatch, ScoringState
    from vista.score.simple import UniformScorer

    batch = _batch(pool)
    empty = CameraBatch(torch.zeros(0, 4, 4), batch.K, batch.width, batch.height)
    return UniformScorer().select(ScoringState(None, empty), batch, count)


def _batch(frames: list):
    from vista.score.base import CameraBatch

    K = frames[0].K
    for f in frames[1:]:
        if not torch.allclose(f.K, K, rtol=1e-4, atol=1e-3) or (f.width, f.height) != (frames[0].width, frames[0].height):
            raise ValueError("data: candidate views must share one pinhole model and image size")
    return CameraBatch(torch.stack([f.c2w for f in frames]), K, frames[0].width, frames[0].height)


# ------------------------------------------------------------------------------------ methods


def make_scorer(name: str, cfg: DictConfig, seed: int, device: str, bounds=None):
    """The Scorer of method `name` with its parameters from cfg.scorers (bounds: the scene box)."""
    node = cfg.scorers.get(name)
    params = OmegaConf.to_container(node, resolve=True) if node is not None else {}
    if name == "fisherrf":
        from vista.score.fisherrf import FisherRFScorer

        return FisherRFScorer(**params)
    if name == "bayesrays":
        from vista.score.bayesrays import BayesRaysScorer

        return BayesRaysScorer(**params)
    if name == "random":
        from vista.score.simple import RandomScorer

        # The selection stream is seeded apart from training so it never shifts training noise.
        return RandomScorer(np.random.default_rng([seed, 7919]))
    if name == "uniform":
        from vista.score.simple import UniformScorer

        return UniformScorer(**params)
    if name == "vista":
        from vista.score.vista_gain import VistaScorer

        if params.pop("scene_bounds", False) and bounds is not None:
            params["bounds"] = bounds
        greedy = params.pop("greedy", False)
        if greedy and params.get("batch_aware"):
            raise ValueError("scorers.vista: greedy and batch_aware are two batch rules; set at most one")
        tie_break = params.pop("tie_break", "index")
        if tie_break not in ("index", "random"):
            raise ValueError(f"scorers.vista.tie_break: expected 'index' or 'random', got {tie_break!r}")
        scorer = VistaScorer(**params, device=device)
        if tie_break == "random":
            scorer.tie_break = np.random.default_rng([seed, 104729])  # apart from training and `random`'s stream
        return GreedyBatch(scorer) if greedy else scorer
    raise ValueError(f"method: unknown method {name!r}; expected one of {list(METHODS)}")


class GreedyBatch:
    """Batch selection for a scorer of the training cameras' coverage (VISTA): pick the best
    candidate, treat it as a training camera (its rays carve the map like a training view's,
    no image needed), rescore, k times. Without it top-k tends to pick near-duplicates."""

    def __init__(self, scorer):
        self.scorer = scorer
        self.name = scorer.name

    def __getattr__(self, name):
        return getattr(self.scorer, name)

    def select(self, state, candidates, k: int) -> list[int]:
        from vista.score.base import CameraBatch, ScoringState, top_k

        if k > len(candidates):
            raise ValueError(f"k: asked for {k} views from a pool of {len(candidates)}")
        picked: list[int] = []
        for _ in range(k):
            train = CameraBatch(torch.cat([state.train.c2w, candidates.c2w[picked]]), state.train.K, state.train.width, state.train.height)
            scores = self.scorer.score(ScoringState(state.model, train, state.train_frames, state.extras), candidates).double().cpu()
            if not picked:
                self.scorer.last_scores = scores
            if picked:
                scores[picked] = -torch.inf
            picked.append(top_k(scores, 1, self.scorer.tie_break)[0])
        return picked


def _sync(device: str) -> None:
    if device.startswith("cuda"):
        import warp as wp

        wp.synchronize_device(device)
        torch.cuda.synchronize()


# ------------------------------------------------------------------------------------ evaluation


class Evaluator:
    """PSNR / SSIM / LPIPS of a trainer's renders at the fixed test views."""

    def __init__(self, cfg: DictConfig, test: list, device: str):
        from vista.metrics.lpips import MIN_SIZE, load_lpips

        self.test = test
        self.device = device
        self.lpips, self.lpips_reason = load_lpips(cfg.lpips.backbone, cfg.lpips.heads, device)
        if self.lpips is not None and min(test[0].width, test[0].height) < MIN_SIZE:
            self.lpips, self.lpips_reason = None, f"test images {test[0].width}x{test[0].height} are below LPIPS's {MIN_SIZE}x{MIN_SIZE} minimum"

    @torch.no_grad()
    def __call__(self, trainer) -> tuple[dict, list[torch.Tensor]]:
        from vista.metrics.image import psnr, ssim

        renders, psnrs, ssims, lpipss = [], [], [], []
        for frame in self.test:
            rgb = trainer.render_frame(frame).rgb.clamp(0.0, 1.0)
            target = frame.rgb.to(self.device)
            psnrs.append(float(psnr(rgb, target)))
            ssims.append(float(ssim(rgb, target)))
            if self.lpips is not None:
                lpipss.append(float(self.lpips(rgb, target)))
            renders.append(rgb)
        metrics = {
            "psnr": float(np.mean(psnrs)),
            "ssim": float(np.mean(ssims)),
            "lpips": float(np.mean(lpipss)) if self.lpips is not None else None,
            "lpips_reason": self.lpips_reason,
        }
        return metrics, renders


# ------------------------------------------------------------------------------------ results


class Results:
    """results.json, written atomically after every change."""

    def __init__(self, path: pathlib.Path, header: dict):
        self.path = path
        self.data = {"schema": SCHEMA, **header, "complete": False, "trials": []}

    @staticmethod
    def load(path: pathlib.Path) -> dict | None:
        if not path.is_file():
            return None
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            log.warning("%s is unreadable; rerunning", path)
            return None
        # Files written before per-method keys held every method's parameters in the protocol.
        scorers = data.get("protocol", {}).pop("scorers", None)
        if scorers is not None:
            for t in data.get("trials", []):
                t.setdefault("scorer", scorers.get(t.get("method"), {}))
        # VISTA trials written before scorers.vista.batch_aware existed ran the paper's gain.
        for t in data.get("trials", []):
            if t.get("method") == "vista" and isinstance(t.get("scorer"), dict):
                t["scorer"].setdefault("batch_aware", False)
        return data

    def trial(self, record: dict) -> dict:
        self.data["trials"].append(record)
        self.save()
        return record

    def save(self) -> None:
        tmp = self.path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.data, indent=1))
        os.replace(tmp, self.path)


def validate_results(data: dict) -> None:
    """Schema check of a results.json document; raises ValueError naming the offending field."""

    def need(obj, key, types, where):
        if key not in obj:
            raise ValueError(f"{where}: missing {key!r}")
        if not isinstance(obj[key], types):
            raise ValueError(f"{where}.{key}: expected {types}, got {type(obj[key]).__name__}")
        return obj[key]

    if need(data, "schema", str, "results") != SCHEMA:
        raise ValueError(f"results.schema: expected {SCHEMA!r}")
    need(data, "complete", bool, "results")
    need(data, "scene", str, "results")
    need(data, "seed", int, "results")
    for t, trial in enumerate(need(data, "trials", list, "results")):
        where = f"results.trials[{t}]"
        if need(trial, "method", str, where) not in METHODS:
            raise ValueError(f"{where}.method: unknown method {trial['method']!r}")
        need(trial, "scene", str, where)
        need(trial, "seed", int, where)
        need(trial, "complete", bool, where)
        need(trial, "initial_views", list, where)
        for r, rnd in enumerate(need(trial, "rounds", list, where)):
            w = f"{where}.rounds[{r}]"
            need(rnd, "round", int, w)
            need(rnd, "selected", list, w)
            need(rnd, "selected_names", list, w)
            if need(rnd, "selection_seconds", (int, float), w) < 0:
                raise ValueError(f"{w}.selection_seconds: negative")
        for e, ev in enumerate(need(trial, "evaluations", list, where)):
            w = f"{where}.evaluations[{e}]"
            for key in ("round", "num_views", "iteration"):
                need(ev, key, int, w)
            for key in ("psnr", "ssim", "selection_seconds"):
                value = need(ev, key, (int, float), w)
                if not math.isfinite(value):
                    raise ValueError(f"{w}.{key}: not finite")
            # Added later: files from earlier runs lack them.
            if "num_gaussians" in ev:
                need(ev, "num_gaussians", int, w)
            if "train_seconds" in ev and not (isinstance(ev["train_seconds"], (int, float)) and ev["train_seconds"] >= 0):
                raise ValueError(f"{w}.train_seconds: expected a non-negative number")
            need(ev, "selected", list, w)
            if ev.get("lpips") is None:
                if not isinstance(ev.get("lpips_reason"), str) or not ev["lpips_reason"]:
                    raise ValueError(f"{w}: lpips is null without lpips_reason")
            elif not isinstance(ev["lpips"], (int, float)):
                raise ValueError(f"{w}.lpips: expected a number or null")


def results_table(data: dict) -> str:
    """Markdown table: one row per method and round (the round's last evaluation)."""
    rows = []
    for trial in data["trials"]:
        last = {}
        for ev in trial["evaluations"]:
            last[ev["round"]] = ev
        for rnd, ev in sorted(last.items()):
            lp = "n/a" if ev["lpips"] is None else f"{ev['lpips']:.4f}"
            rows.append(
                f"| {trial['method']} | {rnd} | {ev['num_views']} | {ev['iteration']} | {ev['psnr']:.3f} | "
                f"{ev['ssim']:.4f} | {lp} | {ev['selection_seconds']:.3f} |"
            )
    head = "| method | round | views | iteration | PSNR | SSIM | LPIPS | selection s |\n|---|---|---|---|---|---|---|---|"
    notes = {ev.get("lpips_reason") for t in data["trials"] for ev in t["evaluations"] if ev.get("lpips") is None}
    note = f"\n\nLPIPS n/a: {sorted(notes)[0]}" if notes else ""
    return f"Scene {data['scene']}, seed {data['seed']}, device {data.get('device', '?')}\n\n{head}\n" + "\n".join(rows) + note


def plot_psnr(data: dict, path: pathlib.Path) -> None:
    # The object-oriented API renders without pyplot, so the caller's backend (a notebook's
    # inline backend, say) is left alone.
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for trial in data["trials"]:
        its = [ev["iteration"] for ev in trial["evaluations"]]
        ax.plot(its, [ev["psnr"] for ev in trial["evaluations"]], marker="o", label=trial["method"])
    ax.set_xlabel("training iteration")
    ax.set_ylabel("test PSNR (dB)")
    ax.set_title(f"{data['scene']} (seed {data['seed']})")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


# ------------------------------------------------------------------------------------ trial


class Logger:
    """run.rrd through vista.viz.Recorder, or nothing (log.rerun=false)."""

    def __init__(self, path: pathlib.Path | None):
        self.recorder = None
        if path is not None:
            from vista.viz.recorder import Recorder

            self.recorder = Recorder(path, application_id="vista-nbv")

    def camera(self, entity: str, frame, rgb=None, step: int | None = None) -> None:
        if self.recorder is None:
            return
        if step is not None:
            self.recorder.set_time(step=step)
        self.recorder.log_camera(entity, frame.K, frame.c2w, frame.width, frame.height, rgb=rgb)

    def gray(self, entity: str, K, c2w, width: int, height: int, image: torch.Tensor, step: int) -> None:
        """A [rows, cols] image in [0, 1] at camera c2w; K is for the full image and is scaled
        when the image was rendered with a pixel stride."""
        if self.recorder is None:
            return
        self.recorder.set_time(step=step)
        rows, cols = image.shape
        K = K.clone().float()
        K[0] *= cols / width
        K[1] *= rows / height
        rgb = image.detach().float().clamp(0, 1)[..., None].expand(rows, cols, 3).cpu()
        self.recorder.log_camera(entity, K, c2w, cols, rows, rgb=rgb)

    def scalar(self, entity: str, value: float, step: int) -> None:
        if self.recorder is not None and value is not None and math.isfinite(value):
            self.recorder.log_scalar(entity, value, step)

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()


@torch.no_grad()
def grow_from_depth(trainer, frame, cfg: DictConfig) -> int:
    """Add Gaussians for a new RGB-D view where the splat does not cover it; returns the count.

    SplaTAM's silhouette rule: every `splat.train.init_stride`-th pixel with valid depth whose
    rendered alpha is below `protocol.grow_alpha` becomes one isotropic Gaussian at the
    back-projected point, with the pixel's colour, opacity `protocol.grow_opacity` and the
    projective scale stride * depth / focal (one stride cell's footprint).
    """
    from vista.splat.model import backproject_depth, rgb_to_sh

    model, device = trainer.model, trainer.device
    stride = int(cfg.splat.train.init_stride)
    depth = frame.depth.to(device)
    K = frame.K.to(device)
    mask = torch.zeros_like(depth, dtype=torch.bool)
    mask[::stride, ::stride] = True
    alpha = model.render(frame.w2c.to(device), K, frame.width, frame.height).alpha
    points, index = backproject_depth(depth, K, frame.c2w.to(device), mask & (alpha < float(cfg.protocol.grow_alpha)))
    count = int(points.shape[0])
    if count == 0:
        return 0
    sigma = (stride * depth.reshape(-1)[index] / (0.5 * (K[0, 0] + K[1, 1]))).clamp(min=1e-7)
    quats = torch.zeros(count, 4, device=device)
    quats[:, 0] = 1.0
    opacity = float(cfg.protocol.grow_opacity)
    rows = {
        "means": points,
        "quats": quats,
        "log_scales": torch.log(sigma)[:, None].repeat(1, 3),
        "opacity_logits": torch.full((count,), math.log(opacity / (1.0 - opacity)), device=device),
        "sh0": rgb_to_sh(frame.rgb.to(device).reshape(-1, 3)[index].clamp(0.0, 1.0))[:, None, :],
        "shN": torch.zeros(count, model.shN.shape[1], 3, device=device),
    }
    model.append(rows, trainer.optimizer)
    trainer.strategy_state.grow(count)
    return count


def _scoring_state(trainer, frames: list):
    from vista.score.base import CameraBatch, ScoringState

    train = CameraBatch(torch.stack([f.c2w for f in frames]), frames[0].K, frames[0].width, frames[0].height)
    return ScoringState(model=trainer.model, train=train, train_frames=list(frames))


def _images(scorer, state, candidates):
    """Gain / uncertainty images [B, rows, cols] of a scorer that defines them, else None."""
    if hasattr(scorer, "voxel_map"):  # VISTA: the VoxelMap's gain image, the quantity G_I averages
        render = scorer.voxel_map(state).render(
            candidates.K, candidates.c2w, candidates.width, candidates.height, far=scorer.far, pixel_stride=scorer.pixel_stride
        )
        return render.gain
    fn = getattr(scorer, "images", None)
    return None if fn is None else fn(state, candidates)


class Trial:
    """One method on one scene and seed, driven phase by phase."""

    def __init__(self, cfg, method, views, trainer, train_ids, evaluator, results, logger, device, seed):
        self.cfg, self.method, self.views = cfg, method, views
        self.trainer, self.train_ids = trainer, list(train_ids)
        self.evaluator, self.results, self.logger = evaluator, results, logger
        self.device, self.seed = device, seed
        self.record = None
        self.train_seconds = 0.0
        self.coverage_scorer = None

    def start(self, evaluations: list[dict] | None = None) -> None:
        # A trial that starts from the shared initial phase inherits its training time.
        self.train_seconds = float(evaluations[-1]["train_seconds"]) if evaluations else 0.0
        self.record = self.results.trial(
            {
                "scene": self.views.scene,
                "method": self.method,
                "seed": self.seed,
                "scorer": scorer_key(self.cfg, self.method),
                "initial_views": list(self.train_ids),
                "initial_names": [self.views.pool[i].name for i in self.train_ids],
                "rounds": [],
                "evaluations": [dict(e) for e in (evaluations or [])],
                "complete": False,
            }
        )

    def evaluate(self, rnd: int, seconds: float, selected: list[int], log_images: bool) -> dict:
        metrics, renders = self.evaluator(self.trainer)
        ev = {
            "round": rnd,
            "num_views": len(self.train_ids),
            "iteration": int(self.trainer.step_count),
            **metrics,
            "selection_seconds": float(seconds),
            "train_seconds": self.train_seconds,
            "num_gaussians": len(self.trainer.model),
            "selected": list(selected),
        }
        if self.record is not None:
            self.record["evaluations"].append(ev)
            self.results.save()
        step = ev["iteration"]
        for key in ("psnr", "ssim", "lpips"):
            if ev[key] is not None:
                self.logger.scalar(f"metrics/{self.method}/{key}", ev[key], step)
        if log_images:
            for t, (frame, rgb) in enumerate(zip(self.views.test[: int(self.cfg.log.test_images)], renders)):
                self.logger.camera(f"world/nbv/{self.method}/test_{t}", frame, rgb=rgb.cpu(), step=step)
        return ev

    def train_phase(self, rnd: int, seconds: float, selected: list[int]) -> list[dict]:
        every = int(self.cfg.protocol.eval_every)
        total = int(self.cfg.protocol.iterations)
        done, out = 0, []
        while done < total:
            chunk = min(every - self.trainer.step_count % every, total - done)
            _sync(self.device)
            start = time.perf_counter()
            self.trainer.train(chunk)
            _sync(self.device)
            self.train_seconds += time.perf_counter() - start
            done += chunk
            if self.trainer.step_count % every == 0 or done == total:
                out.append(self.evaluate(rnd, seconds, selected, log_images=done == total))
        return out

    def select(self, rnd: int, scorer) -> tuple[list[int], float]:
        remaining = [i for i in range(len(self.views.pool)) if i not in self.train_ids]
        k = int(self.cfg.protocol.views_per_round)
        if k > len(remaining):
            raise ValueError(f"protocol.views_per_round: {k} views asked from a pool of {len(remaining)} remaining")
        frames = [self.views.pool[i] for i in self.train_ids]
        candidates = _batch([self.views.pool[i] for i in remaining])
        state = _scoring_state(self.trainer, frames)
        _sync(self.device)
        start = time.perf_counter()
        local = scorer.select(state, candidates, k)
        _sync(self.device)
        seconds = time.perf_counter() - start
        if self.device.startswith("cuda"):
            # Hand the selection's buffers (FisherRF's candidate diagonals: GiBs) back to the
            # driver, so that sweep jobs sharing the GPU can use them.
            torch.cuda.empty_cache()
        chosen = [remaining[i] for i in local]
        # How many candidates share the best score (of the first pick): a saturated gain shows here.
        scores = getattr(scorer, "last_scores", None)
        ties = None if scores is None or len(scores) == 0 else int((scores == scores.max()).sum())
        step = int(self.trainer.step_count)
        # Fixed entity names per slot (the STEP timeline tells the rounds apart) keep the
        # recording's blueprint to a handful of views.
        for slot, i in enumerate(chosen):
            self.logger.camera(f"world/nbv/{self.method}/selected_{slot}", self.views.pool[i], rgb=self.views.pool[i].rgb, step=step)
        count = int(self.cfg.log.gain_images)
        if count and self.logger.recorder is not None:
            # The picked candidates first, then the others in pool order.
            order = (list(local) + [b for b in range(len(candidates)) if b not in local])[:count]
            images = _images(scorer, state, candidates.subset(order))
            if images is not None:
                for slot, b in enumerate(order):
                    frame = self.views.pool[remaining[b]]
                    self.logger.gray(f"world/nbv/{self.method}/gain_{slot}", frame.K, frame.c2w, frame.width, frame.height, images[slot].cpu(), step)
        coverage = self.coverage(state, candidates.subset(local))
        for i in chosen:
            if self.cfg.protocol.grow and self.views.pool[i].depth is not None:
                grow_from_depth(self.trainer, self.views.pool[i], self.cfg)
            self.trainer.add_view(self.views.pool[i])
        self.train_ids += chosen
        self.record["rounds"].append(
            {"round": rnd, "selected": chosen, "selected_names": [self.views.pool[i].name for i in chosen], "selection_seconds": float(seconds),
             "top_score_ties": ties, "coverage": coverage}
        )
        self.results.save()
        return chosen, seconds

    def coverage(self, state, picks) -> dict:
        """Share of the test views' pixels that end in unobserved voxels of the VISTA map (scorers.vista's
        grid, whatever the method) and how much of it the round's picks cover (vista/map/coverage.py)."""
        if self.coverage_scorer is None:
            scorer = make_scorer("vista", self.cfg, self.seed, self.device, self.views.bounds)
            self.coverage_scorer = getattr(scorer, "scorer", scorer)  # a GreedyBatch wraps the VistaScorer
        return self.coverage_scorer.coverage(state, _batch(self.views.test), picks).to_dict()

    def finish(self) -> None:
        self.record["complete"] = True
        self.results.save()


# ------------------------------------------------------------------------------------ driver


def _trainer(cfg, frames, device, seed):
    from vista.splat.trainer import Trainer

    config = OmegaConf.to_container(cfg.splat.train, resolve=True)
    if dataset_kind(cfg) != "sim" and cfg.dataset.get("background") is not None:
        # Transparent pixels were composited on the dataset's background: train and render on it.
        config["background"] = list(cfg.dataset.background)
    return Trainer(None, frames, config, device=device, seed=seed)


def _snapshot(trainer):
    """A deep copy of a trainer (model, optimizer moments, strategy state, generator)."""
    # The last render holds a non-leaf autograd graph, which cannot be copied; nothing reads it
    # before the next step overwrites it.
    trainer.last_output = None
    return copy.deepcopy(trainer)


def run(cfg: DictConfig, out_dir: str | os.PathLike) -> dict:
    """Run the configured study into `out_dir`; returns the results.json document."""
    validate(cfg)
    from vista import device as vista_device

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    device = vista_device.resolve(cfg.device)
    seed = int(cfg.seed)
    key = protocol_key(cfg)
    key["device"] = device  # numbers are reproducible per device only
    names = method_names(cfg)
    path = out / "results.json"
    previous = Results.load(path)
    same = previous is not None and previous.get("protocol") == key and not cfg.force
    # A finished trial is kept when the shared protocol and its own method's parameters match.
    keep = [t for t in (previous or {}).get("trials", []) if same and t.get("complete") and t["method"] in names
            and t.get("scorer") == scorer_key(cfg, t["method"])]
    if same and previous.get("complete") and sorted(t["method"] for t in keep) == sorted(names):
        log.info("%s is complete: skipping (force=true reruns)", path)
        print(results_table(previous))
        return previous

    plain = OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"])
    if previous is not None and previous.get("protocol") != key:
        log.warning("%s was written with a different configuration: rerunning every trial", path)
    elif previous is not None:
        redo = sorted({t["method"] for t in previous.get("trials", []) if t.get("complete")} - {t["method"] for t in keep})
        if redo:
            log.warning("%s: rerunning %s (their parameters changed, or force=true)", path, redo)
    (out / "config.yaml").write_text(OmegaConf.to_yaml(plain, resolve=True))
    views = load_views(cfg, device)
    if not views.test:
        raise ValueError("data: no test views (data.test_size / data.max_test must be >= 1)")
    evaluator = Evaluator(cfg, views.test, device)
    initial = initial_indices(cfg, views.pool, seed)
    results = Results(path, {"scene": views.scene, "seed": seed, "device": device, "protocol": key, "methods": names})
    for t in keep:
        results.data["trials"].append(t)
    results.save()
    todo = [n for n in names if n not in {t["method"] for t in keep}]
    logger = Logger(out / "run.rrd" if cfg.log.rerun else None)
    try:
        for slot, i in enumerate(initial):
            logger.camera(f"world/nbv/initial_{slot}", views.pool[i], rgb=views.pool[i].rgb, step=0)
        base, base_evals = None, None
        for name in todo:
            torch.manual_seed(seed)
            if base is None or not cfg.protocol.share_initial:
                trainer = _trainer(cfg, [views.pool[i] for i in initial], device, seed)
                trial = Trial(cfg, name, views, trainer, initial, evaluator, results, logger, device, seed)
                trial.start()
                base_evals = trial.train_phase(0, 0.0, [])
                base = _snapshot(trainer) if cfg.protocol.share_initial else None
            else:
                trainer = _snapshot(base)
                trial = Trial(cfg, name, views, trainer, initial, evaluator, results, logger, device, seed)
                trial.start(base_evals)
            scorer = make_scorer(name, cfg, seed, device, views.bounds)
            for rnd in range(1, int(cfg.protocol.rounds) + 1):
                chosen, seconds = trial.select(rnd, scorer)
                log.info("%s round %d: selected %s in %.3f s", name, rnd, chosen, seconds)
                trial.train_phase(rnd, seconds, chosen)
            trial.finish()
        results.data["trials"].sort(key=lambda t: names.index(t["method"]))
        results.data["complete"] = True
        results.save()
    finally:
        logger.close()
    (out / "results.md").write_text(results_table(results.data) + "\n")
    plot_psnr(results.data, out / "psnr.png")
    print(results_table(results.data))
    return results.data


def main() -> None:
    import hydra
    from hydra.core.hydra_config import HydraConfig

    @hydra.main(version_base=None, config_path=str(config_dir()), config_name="nbv")
    def _main(cfg: DictConfig) -> None:
        run(cfg, HydraConfig.get().runtime.output_dir)

    _main()


if __name__ == "__main__":
    sys.exit(main())
