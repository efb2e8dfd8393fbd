"""`run(cfg, out_dir)`: the object-search benchmark of one config (every selected method on one
scene, query and seed) into one run directory: python -m experiments.explore.

    out_dir/results.json            every episode of the run (schema: vista.study.explore.results), rewritten
                                    atomically after each one (vista.study.results)
    out_dir/results.md              the table of the run's episodes (also printed)
    out_dir/trajectories.png        every episode's top-down trajectory side by side
    out_dir/config.yaml             the resolved config
    out_dir/<method>/results.md     the episode's row; trajectory.png (top-down, blue to red by
                                    time); perception.png (the perception trace: the target's
                                    relevance and voxels over time, the events); run.rrd (Rerun,
                                    `log.rerun`)

All methods share the scene, the start, the robot, its limits, the budget, the map pipeline and
the detection rule; they differ only in the planner. Resume (vista.study.resume): an episode
written by the same code (source hash), with the same shared protocol and the same method
parameters, is kept; anything else reruns (`resume.force=true` reruns everything,
`resume.ignore_code=true` keeps episodes of other code). A Hydra multirun over seeds, scenes,
distances and queries is a sweep; `python -m experiments.explore report DIR` aggregates it.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import pathlib
from collections.abc import Mapping

from omegaconf import DictConfig, OmegaConf

from vista.config import ConfigError, to_config
from vista.explore.config import EpisodeConfig
from vista.explore.episode import Episode, episode_budget
from vista.explore.truth import SearchTruth
from vista.sim.capture import robot_for
from vista.study.configs import EPISODE_KEYS, VERSION_BASE, config_dir
from vista.study.explore.results import SCHEMA, Results, episode_table
from vista.study.methods import MethodContext, build_method, method_configs, method_params
from vista.study.progress import Progress
from vista.study.provenance import code_version
from vista.study.results import load_json, write_text
from vista.study.resume import plan_resume

log = logging.getLogger("vista.explore")

__all__ = ["VERSION_BASE", "compose", "config_root", "episode_config", "make_episode", "make_scene_of", "protocol_key",
           "run", "validate"]


def config_root() -> pathlib.Path:
    """The explore study's config root, configs/explore: its own `method`, `preset` and `encoder`
    options come first, so `+preset=paper` and `method=vista` mean the explore ones (the NBV
    study has groups of the same names at configs/), and configs/ (vista.study.configs.config_dir)
    follows on the search path for the shared groups (scene, splat, semantic, encoder, plan, robot)."""
    root = config_dir() / "explore"
    if not (root / "explore.yaml").is_file():
        raise FileNotFoundError(f"configs: {root / 'explore.yaml'} does not exist")
    return root


def slug(text) -> str:
    """A folder name from free text: lower case, runs of other characters as one '-'
    ("find the ladder" -> "find-the-ladder")."""
    import re

    return re.sub(r"[^a-z0-9]+", "-", str(text).lower()).strip("-") or "query"


def perception_suffix(perception) -> str:
    """The run directory's suffix of a perception rung: none for "learned" (the layout of the
    committed runs), "_oracle_map" and the like for the others, so rungs never share a results.json."""
    return "" if perception == "learned" else f"_{perception}"


for _name, _fn in (("vista_configs", lambda: str(config_dir())), ("vista_slug", slug),
                   ("vista_perception_suffix", perception_suffix)):
    if not OmegaConf.has_resolver(_name):
        OmegaConf.register_new_resolver(_name, _fn)


def compose(overrides=(), *, hydra_config: bool = False):
    """The explore config with `overrides`, as the entry point composes it (tests, notebooks)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(config_root()), version_base=VERSION_BASE):
        return hydra_compose("explore", overrides=list(overrides), return_hydra_config=hydra_config)


def _plain(node) -> dict:
    return json.loads(json.dumps(OmegaConf.to_container(node, resolve=True)))


def episode_config(cfg: DictConfig | Mapping) -> EpisodeConfig:
    """The EpisodeConfig of a composed explore config (a node or a mapping): each field from its
    key (vista.study.configs.EPISODE_KEYS: planning.margin, splat.streaming; every other field at
    the root under its own name), converted by vista.config.to_config; a missing key keeps the
    field's default."""
    values = _plain(cfg) if OmegaConf.is_config(cfg) else cfg
    picked = {}
    for name in (f.name for f in dataclasses.fields(EpisodeConfig)):
        node, path = values, EPISODE_KEYS.get(name, name).split(".")
        for depth, key in enumerate(path):
            if not isinstance(node, Mapping):
                raise ConfigError(f"{'.'.join(path[:depth]) or 'config'}: expected a mapping, got {node!r}")
            if key not in node:
                break
            node = node[key]
        else:
            picked[name] = node
    return to_config(EpisodeConfig, picked, "")


def validate(cfg: DictConfig) -> None:
    """ValueError for a config that cannot run, before any work."""
    method_configs(cfg.method)
    for key in ("seed", "scene_seed"):
        value = cfg.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"{key}: expected an integer >= 0, got {value!r}")
    from vista.sim.scene import PRESETS

    if cfg.scene.name not in PRESETS:
        raise ValueError(f"scene.name: {cfg.scene.name!r} is unknown; expected one of {sorted(PRESETS)}")
    for key in ("text", "target"):
        value = cfg.query.get(key)
        if not isinstance(value, str) or not value.strip():
            raise ValueError(f"query.{key}: expected a non-empty string, got {value!r}")
    episode_config(cfg)


def protocol_key(cfg: DictConfig, device: str) -> dict:
    """What every episode of the run shares (the resume key): scene, query, seed, robot, episode
    config, device."""
    return {"scene": {"name": cfg.scene.name, "seed": int(cfg.scene_seed), "layout": _plain(cfg.scene.layout)},
            "query": _plain(cfg.query), "seed": int(cfg.seed), "device": device, "robot": _plain(cfg.robot),
            "episode": episode_config(cfg).to_dict()}


def make_scene_of(cfg: DictConfig):
    """The scene of a config (scene.name, scene_seed, scene.layout)."""
    from vista.sim import make_scene

    return make_scene(str(cfg.scene.name), seed=int(cfg.scene_seed), **_plain(cfg.scene.layout))


def make_episode(cfg: DictConfig, method: str | None = None, *, scene=None, robot=None, encoders=None, observers=(),
                 progress=None) -> Episode:
    """The Episode of a composed explore config for one of its selected methods, as `run` makes it.

        episode = make_episode(compose(["+preset=tiny", "method=[vista]"]))
        result = episode.run()                       # or episode.step() until episode.done

    Args:
        cfg: the composed config (`compose(overrides)`).
        method: the name of a selected method (a key of cfg.method; default: the first).
        scene: the config's scene when already made (default: make_scene_of(cfg)).
        robot: a vista.robot RobotInterface the caller owns (default: `make_robot(cfg.robot)`,
            closed by the episode).
        encoders, observers, progress: as Episode.
    """
    validate(cfg)
    from vista import device as vista_device
    from vista.robot import make_robot

    configs = method_configs(cfg.method)
    name = next(iter(configs)) if method is None else method
    if name not in configs:
        raise ValueError(f"method: {name!r} is not selected; expected one of {list(configs)} (cfg.method)")
    device = vista_device.resolve(cfg.device)
    scene = make_scene_of(cfg) if scene is None else scene
    planner = build_method(name, configs[name], MethodContext(name, int(cfg.seed), device))
    config = episode_config(cfg)
    own = robot is None
    if own:
        robot = make_robot(cfg.robot, scene=scene)
    try:
        return Episode(scene, str(cfg.query.text), planner, config, int(cfg.seed), target=str(cfg.query.target),
                       device=device, robot=robot, own_robot=own, encoders=encoders, observers=observers,
                       progress=progress, method_params=method_params(configs[name]))
    except BaseException:
        if own:
            robot.close()
        raise


def run(cfg: DictConfig, out_dir) -> list[dict]:
    """Run every selected method's episode into `out_dir` (module docstring); returns the records."""
    validate(cfg)
    from vista import device as vista_device
    from vista.explore.mapping import episode_encoders
    from vista.robot import make_robot
    from vista.study.explore.plots import plot_perception, plot_trajectory

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    device = vista_device.resolve(cfg.device)
    code = code_version()
    configs = method_configs(cfg.method)
    names = list(configs)
    params = {name: method_params(c) for name, c in configs.items()}
    key = protocol_key(cfg, device)
    path = out / "results.json"
    previous = load_json(path)
    plan = plan_resume(previous, protocol=key, code=code, params=params, trial_id="episode", schema=SCHEMA,
                       force=bool(cfg.resume.force), ignore_code=bool(cfg.resume.ignore_code))
    if previous is not None and plan.rerun:
        log.warning("%s: keeping %s, rerunning %s", path, [t["episode"] for t in plan.keep], plan.rerun)
    write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    episode_cfg = episode_config(cfg)
    results = Results(path, {"code": code, "device": device, "protocol": key, "methods": names})
    results.data["trials"].extend(plan.keep)
    results.save()
    todo = [name for name in names if name in plan.rerun]
    scene = make_scene_of(cfg) if todo else None
    budget = episode_cfg.sim.budget if scene is None else episode_budget(
        episode_cfg, SearchTruth.of(scene, str(cfg.query.target), episode_cfg.success.radius).shortest_path,
        robot_for(scene))
    steps = int(round(budget / episode_cfg.sim.dt))
    progress = Progress(len(todo) * steps, f"explore {cfg.scene.name} seed {int(cfg.scene_seed)} {cfg.query.text!r}")
    encoders = None
    try:
        for done, name in enumerate(todo):
            if encoders is None and episode_cfg.perception == "learned":  # the oracle rungs embed nothing
                encoders = episode_encoders(episode_cfg, scene.labels, device)
            folder = out / name
            folder.mkdir(parents=True, exist_ok=True)
            recording = None
            if cfg.log.rerun:
                from vista.explore.recording import EpisodeRecording

                recording = EpisodeRecording(folder / "run.rrd", scene, every=int(cfg.log.frames_every),
                                             threshold=episode_cfg.detect.threshold)

            def advance(t, base=done * steps):
                progress.done = base
                progress.advance(int(round(t / episode_cfg.sim.dt)))

            try:
                with make_robot(cfg.robot, scene=scene) as robot:
                    result = make_episode(cfg, name, scene=scene, robot=robot, encoders=encoders,
                                          observers=[] if recording is None else [recording], progress=advance).run()
            finally:
                if recording is not None:
                    recording.close()
            result.episode = name
            record = results.add(result.to_dict())
            write_text(folder / "results.md", episode_table([record]) + "\n")
            plot_trajectory(scene, record, folder / "trajectory.png")
            plot_perception(record, folder / "perception.png")
            progress.done = (done + 1) * steps
            outcome = "success" if result.success else result.failure
            ttr = "" if result.ttr is None else f" in {result.ttr:.1f} s"
            progress.note(f"{name}: {outcome}{ttr}, SPL {100 * result.spl:.1f} %, path {result.path_length:.2f} m, "
                          f"real-time x{result.real_time_factor:.2f} ({done + 1}/{len(todo)} episodes of this run)")
        results.data["trials"].sort(key=lambda t: names.index(t["episode"]))
        results.data["complete"] = True
        results.save()
    finally:
        progress.close()
    table = episode_table(results.data["trials"])
    write_text(out / "results.md", table + "\n")
    if todo:
        from vista.study.explore.plots import plot_trajectories

        plot_trajectories(scene, results.data["trials"], out / "trajectories.png")
    print(table)
    return results.data["trials"]
