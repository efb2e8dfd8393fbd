"""One method on one scene and seed, phase by phase: train, select, grow, evaluate, record.

    trial = Trial(cfg, name, views, trainer, initial, evaluator, results, logger, device, seed)
    trial.start(); trial.train_phase(0, 0.0, [])
    chosen, seconds = trial.select(1, scorer); trial.train_phase(1, seconds, chosen); trial.finish(out)

Decisions:
- Selection time covers everything a method computes to choose (its map or Fisher / Hessian
  passes over the training views plus the candidates), device synchronised before the clock
  stops. Before a method's first timed selection a copy of its scorer (own random state, so no
  draw is used up) selects once from two candidates on a fresh state: Warp compiles or loads its
  kernels there, and that untimed call's wall time is recorded apart as the trial's
  `warmup_seconds` (why: docs/decisions.md, vista/study/nbv/trial.py).
- Growth: a selected view that carries depth (the simulator's) also adds Gaussians where the
  current splat does not cover it (`grow_from_depth`, SplaTAM's alpha < 0.5 rule). RGB-only
  views rely on densification. Growth is deterministic, so it does not break "same seed, same
  training noise".
- Each round records, besides its picks and their time, `coverage`: the share of the test views'
  pixels whose rays end in still-unobserved voxels and how much of it the picks' rays reach first
  (`vista.map.coverage`), measured in one VISTA map (`coverage` in configs/nbv.yaml) of the
  method's splat and training views at selection time, after the clock stops and before the picks
  train: the same yardstick for every method, whatever its own score (docs/nbv_fidelity.md).
- Each evaluation records PSNR / SSIM / LPIPS, the trial's training wall time so far
  (`train_seconds`, device synchronised; a trial continuing from the shared initial phase counts
  that phase once) and the number of Gaussians.
- The finished splat of each trial is written beside results.json as `splat_<method>.ply` (the
  Inria 3DGS layout that splat viewers open) and `splat_<method>.pt` (GaussianModel.save: the
  checkpoint GaussianModel.load reads), unless `log.splat=false`.
"""

from __future__ import annotations

import copy
import logging
import math
import pathlib
import time

import numpy as np
import torch
from omegaconf import DictConfig

from vista.study.nbv.views import camera_batch

log = logging.getLogger(__name__)


def sync(device: str) -> None:
    if device.startswith("cuda"):
        import warp as wp

        wp.synchronize_device(device)
        torch.cuda.synchronize()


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


class Logger:
    """run.rrd through vista.viz.Recorder (and a live viewer with log.spawn / log.connect), or nothing."""

    def __init__(self, path: pathlib.Path | None, *, spawn: bool = False, connect: str | None = None):
        self.recorder = None
        if path is not None:
            from vista.viz.recorder import Recorder

            self.recorder = Recorder(path, application_id="vista-nbv", spawn=spawn, connect=connect)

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
    alpha = model.render(frame.camera).alpha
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


def coverage_scorer(cfg: DictConfig, bounds, device: str):
    """The VistaScorer whose map `rounds[].coverage` is measured in (`cfg.coverage`; bounds: the
    simulated scene's box or None)."""
    from vista.score.vista_gain import VistaScorer

    c = cfg.coverage
    return VistaScorer(resolution=int(c.resolution), min_opacity=float(c.min_opacity),
                       bounds=bounds if c.scene_bounds else None, tie_break="index", device=device)


def camera_batches(frames: list) -> list:
    """The frames' cameras as one vista.cameras.Cameras per camera model (width, height, K), in
    first-seen order."""
    from vista.cameras import Cameras

    groups: dict[tuple, list] = {}
    for frame in frames:
        groups.setdefault((frame.width, frame.height, tuple(frame.K.flatten().tolist())), []).append(frame)
    return [Cameras(group[0].K, torch.stack([f.c2w for f in group]), group[0].width, group[0].height)
            for group in groups.values()]


def scoring_state(trainer, frames: list):
    from vista.score.base import ScoringState

    return ScoringState(model=trainer.model, train=camera_batch(frames), train_frames=list(frames))


def gain_images(scorer, state, candidates):
    """Gain / uncertainty images [B, rows, cols] of a scorer that defines them, else None."""
    if hasattr(scorer, "voxel_map"):  # VISTA: the VoxelMap's gain image, the quantity G_I averages
        from vista.score.gain import render_gains

        return render_gains(scorer.voxel_map(state), candidates, far=scorer.far, pixel_stride=scorer.pixel_stride).gain
    fn = getattr(scorer, "images", None)
    return None if fn is None else fn(state, candidates)


class Trial:
    """One method on one scene and seed, driven phase by phase (module docstring)."""

    def __init__(self, cfg, method, views, trainer, train_ids, evaluator, results, logger, device, seed, params, progress=None):
        self.cfg, self.method, self.views = cfg, method, views
        self.trainer, self.train_ids = trainer, list(train_ids)
        self.evaluator, self.results, self.logger = evaluator, results, logger
        self.device, self.seed, self.params = device, seed, params
        self.progress = progress
        self.record = None
        self.train_seconds = 0.0
        self.warmed = False
        self.coverage_scorer = self.test_cameras = None

    def start(self, evaluations: list[dict] | None = None) -> None:
        # A trial that starts from the shared initial phase inherits its training time.
        self.train_seconds = float(evaluations[-1]["train_seconds"]) if evaluations else 0.0
        self.record = self.results.trial(
            {
                "scene": self.views.scene,
                "method": self.method,
                "seed": self.seed,
                "params": self.params,
                "initial_views": list(self.train_ids),
                "initial_names": [self.views.pool[i].name for i in self.train_ids],
                "init_points": None if self.views.points is None else int(self.views.points[0].shape[0]),
                "warmup_seconds": None,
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
            sync(self.device)
            start = time.perf_counter()
            self.trainer.train(chunk)
            sync(self.device)
            self.train_seconds += time.perf_counter() - start
            done += chunk
            if self.progress is not None:
                self.progress.advance(chunk)
            if self.trainer.step_count % every == 0 or done == total:
                out.append(self.evaluate(rnd, seconds, selected, log_images=done == total))
        return out

    def warm_up(self, scorer, frames: list, candidates) -> None:
        """One untimed selection by a copy of the scorer (kernels compiled / loaded), timed apart."""
        try:
            twin = copy.deepcopy(scorer)
        except Exception as error:  # a scorer that cannot be copied: its first round includes compilation
            log.warning("%s: scorer cannot be copied for a warm-up (%s); round 1's time includes its set-up", self.method, error)
            return
        count = min(2, len(candidates))
        sync(self.device)
        start = time.perf_counter()
        twin.select(scoring_state(self.trainer, frames), candidates[:count], 1)
        sync(self.device)
        self.record["warmup_seconds"] = time.perf_counter() - start

    def select(self, rnd: int, scorer) -> tuple[list[int], float]:
        remaining = [i for i in range(len(self.views.pool)) if i not in self.train_ids]
        k = int(self.cfg.protocol.views_per_round)
        if k > len(remaining):
            raise ValueError(f"protocol.views_per_round: {k} views asked from a pool of {len(remaining)} remaining")
        frames = [self.views.pool[i] for i in self.train_ids]
        candidates = camera_batch([self.views.pool[i] for i in remaining])
        if not self.warmed:
            self.warm_up(scorer, frames, candidates)
            self.warmed = True
        state = scoring_state(self.trainer, frames)
        sync(self.device)
        start = time.perf_counter()
        local = scorer.select(state, candidates, k)
        sync(self.device)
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
            images = gain_images(scorer, state, candidates[order])
            if images is not None:
                for slot, b in enumerate(order):
                    frame = self.views.pool[remaining[b]]
                    self.logger.gray(f"world/nbv/{self.method}/gain_{slot}", frame.K, frame.c2w, frame.width, frame.height, images[slot].cpu(), step)
        coverage = self.coverage(state, candidates[local])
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
        """The round's `coverage` record (module docstring): the test views' pixels that end in
        unobserved voxels of the coverage map of `state`, and the picks' cover of them."""
        from vista.map.coverage import UnobservedCoverage

        if self.coverage_scorer is None:
            self.coverage_scorer = coverage_scorer(self.cfg, self.views.bounds, self.device)
            self.test_cameras = camera_batches(self.views.test)
        parts = [self.coverage_scorer.coverage(state, test, picks) for test in self.test_cameras]
        total = UnobservedCoverage(*(sum(getattr(p, key) for p in parts) for key in ("test_pixels", "unobserved_pixels", "covered_pixels")))
        return total.to_dict()

    def finish(self, out_dir: pathlib.Path) -> None:
        if self.cfg.log.splat:
            model = self.trainer.model
            model.save_ply(out_dir / f"splat_{self.method}.ply")
            model.save(out_dir / f"splat_{self.method}.pt")
            self.record["splat"] = {"ply": f"splat_{self.method}.ply", "checkpoint": f"splat_{self.method}.pt"}
        self.record["complete"] = True
        self.results.save()
