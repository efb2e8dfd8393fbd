"""`run(cfg, out_dir)`: the whole NBV study of one config into one run directory.

Every method gets the same initial views, the same initial splat and the same training noise
(frame order, initialisation): methods differ only by the views they choose. With several methods
in one process the initial training phase, identical for all, runs once and each method continues
from a deep copy of that trainer (`protocol.share_initial`); a sweep of one method per job trains
it in every job.

Resume: the run directory's results.json is rewritten after every evaluation; a rerun keeps each
finished trial written by the same code with the same shared protocol and the same method
parameters (`vista.study.resume`), and runs the others from the start. `resume.force=true` reruns
everything, `resume.ignore_code=true` keeps trials written by other code. On the CPU a run is
deterministic for a seed, so a resumed trial reproduces the numbers it lost; on CUDA the
backward's float atomics make a retrained initial phase agree with the first one only to
rounding, which grows over training.
"""

from __future__ import annotations

import copy
import logging
import os
import pathlib

import torch
from omegaconf import DictConfig, OmegaConf

from vista.study.methods import build_method, method_configs, method_params
from vista.study.nbv.config import plain_config, protocol_key, validate
from vista.study.nbv.methods import NBVContext
from vista.study.nbv.results import Results, plot_psnr, results_table
from vista.study.nbv.trial import Evaluator, Logger, Trial
from vista.study.nbv.views import initial_indices, load_views
from vista.study.progress import Progress
from vista.study.provenance import code_version
from vista.study.results import load_json, write_text
from vista.study.resume import plan_resume

log = logging.getLogger("vista.study.nbv")


def make_trainer(cfg: DictConfig, frames: list, device: str, seed: int, points=None):
    """The splat trainer of the initial views (from `points` when the dataset gives SfM points)."""
    from vista.splat.model import GaussianModel
    from vista.splat.trainer import Trainer

    config = OmegaConf.to_container(cfg.splat.train, resolve=True)
    if "background" in cfg.dataset:
        # Transparent pixels were composited on the dataset's background: train and render on it.
        config["background"] = list(cfg.dataset.background)
    model = None
    if points is not None:
        import numpy as np

        xyz, rgb = points
        cap = config.get("init_max_points")
        if cap is not None and xyz.shape[0] > cap:
            keep = np.sort(np.random.default_rng(seed).choice(xyz.shape[0], size=int(cap), replace=False))
            xyz, rgb = xyz[keep], None if rgb is None else rgb[keep]
        rgb = np.full_like(xyz, 0.5) if rgb is None else rgb
        model = GaussianModel.from_points(xyz, rgb, sh_degree=int(config.get("sh_degree", 3)),
                                          opacity=float(config.get("init_opacity", 0.1)), device=device)
    return Trainer(model, frames, config, device=device, seed=seed)


def snapshot(trainer):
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
    key = protocol_key(cfg, device)
    code = code_version()
    configs = method_configs(cfg.method)
    names = list(configs)
    params = {name: method_params(c) for name, c in configs.items()}
    path = out / "results.json"
    previous = load_json(path)
    plan = plan_resume(previous, protocol=key, code=code, params=params, force=bool(cfg.resume.force),
                       ignore_code=bool(cfg.resume.ignore_code))
    if plan.nothing_to_do and previous.get("complete"):
        log.info("%s is complete: skipping (resume.force=true reruns)", path)
        print(results_table(previous))
        return previous
    if previous is not None:
        log.warning("%s: keeping %s, rerunning %s", path, [t["method"] for t in plan.keep],
                    {name: why for name, why in plan.rerun.items()})
    write_text(out / "config.yaml", OmegaConf.to_yaml(plain_config(cfg), resolve=True))
    views = load_views(cfg, device)
    if not views.test:
        raise ValueError("data: no test views (data.test_size / data.max_test must be >= 1)")
    evaluator = Evaluator(cfg, views.test, device)
    initial = initial_indices(cfg, views.pool, seed)
    results = Results(path, {"code": code, "scene": views.scene, "seed": seed, "device": device, "protocol": key, "methods": names})
    results.data["trials"].extend(plan.keep)
    results.save()
    todo = [n for n in names if n in plan.rerun]
    scorers = {n: build_method(n, configs[n], NBVContext(n, seed, device, views.bounds)) for n in todo}
    p = cfg.protocol
    phases = len(todo) * int(p.rounds) + (1 if p.share_initial else len(todo))
    progress = Progress(phases * int(p.iterations), f"nbv {views.scene} seed {seed}")
    logger = Logger(out / "run.rrd" if cfg.log.rerun else None, spawn=bool(cfg.log.spawn), connect=cfg.log.connect)
    try:
        for slot, i in enumerate(initial):
            logger.camera(f"world/nbv/initial_{slot}", views.pool[i], rgb=views.pool[i].rgb, step=0)
        base, base_evals = None, None
        for name in todo:
            torch.manual_seed(seed)
            if base is None or not p.share_initial:
                trainer = make_trainer(cfg, [views.pool[i] for i in initial], device, seed, views.points)
                trial = Trial(cfg, name, views, trainer, initial, evaluator, results, logger, device, seed, params[name], progress)
                trial.start()
                base_evals = trial.train_phase(0, 0.0, [])
                base = snapshot(trainer) if p.share_initial else None
            else:
                trial = Trial(cfg, name, views, snapshot(base), initial, evaluator, results, logger, device, seed, params[name], progress)
                trial.start(base_evals)
            for rnd in range(1, int(p.rounds) + 1):
                chosen, seconds = trial.select(rnd, scorers[name])
                log.info("%s round %d: selected %s in %.3f s", name, rnd, chosen, seconds)
                trial.train_phase(rnd, seconds, chosen)
            trial.finish(out)
            last = trial.record["evaluations"][-1]
            progress.note(f"{name} finished: PSNR {last['psnr']:.2f} dB, SSIM {last['ssim']:.3f} "
                          f"({todo.index(name) + 1}/{len(todo)} methods of this run)")
        results.data["trials"].sort(key=lambda t: names.index(t["method"]))
        results.data["complete"] = True
        results.save()
    finally:
        progress.close()
        logger.close()
    write_text(out / "results.md", results_table(results.data) + "\n")
    plot_psnr(results.data, out / "psnr.png")
    print(results_table(results.data))
    return results.data
