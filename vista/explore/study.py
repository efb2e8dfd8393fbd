"""`run(cfg, out_dir)`: the object-search benchmark of one config (every selected method on one
scene, query and seed) into one run directory: python -m experiments.explore.

    out_dir/<method>/results.json   the episode (schema: vista.explore.results), written atomically
    out_dir/<method>/results.md     its one-row table
    out_dir/<method>/trajectory.png top-down path coloured by time (blue to red)
    out_dir/<method>/run.rrd        Rerun recording (log.rerun)
    out_dir/results.md              the table of this run's episodes (also printed)
    out_dir/config.yaml             the resolved config

All methods share the scene, the start, the robot, its limits, the budget, the map pipeline and
the detection rule; they differ only in the planner. Resume: an episode whose results.json was
written by the same code (source hash), with the same shared protocol and the same method
parameters, is kept; anything else reruns (`resume.force=true` reruns everything,
`resume.ignore_code=true` keeps episodes of other code). A Hydra multirun over seeds, scenes,
distances and queries is a sweep; `python -m experiments.explore report DIR` aggregates it.
"""

from __future__ import annotations

import json
import logging
import pathlib

from omegaconf import DictConfig, OmegaConf

from vista.explore.config import EpisodeConfig
from vista.explore.episode import Episode
from vista.explore.methods import MethodContext, build_method
from vista.explore.results import episode_table, validate_results, write_episode
from vista.explore.shared import Progress, code_version, load_json, short, write_text

log = logging.getLogger("vista.explore")

__all__ = ["config_root", "configs_folder", "episode_dir", "method_configs", "protocol_key", "resume_decision", "run",
           "validate"]

# Hydra composes the explore config with this version's semantics (as every entry point does).
VERSION_BASE = "1.3"


def configs_folder() -> pathlib.Path:
    """The project's configs/ folder (its shared groups: scene, splat, semantic, encoder, plan)."""
    folder = pathlib.Path(__file__).resolve().parents[2] / "configs"
    if not (folder / "explore" / "explore.yaml").is_file():
        raise FileNotFoundError(f"configs: {folder / 'explore' / 'explore.yaml'} does not exist")
    return folder


def config_root() -> pathlib.Path:
    """The explore study's config root, configs/explore: its own `method` and `preset` groups come
    first, so `+preset=paper` and `method=vista` mean the explore ones (the NBV study has groups of
    the same names), and configs/ is appended to the search path for the shared groups."""
    return configs_folder() / "explore"


if not OmegaConf.has_resolver("vista_configs"):
    OmegaConf.register_new_resolver("vista_configs", lambda: str(configs_folder()))


def compose(overrides=(), *, hydra_config: bool = False):
    """The explore config with `overrides`, as the entry point composes it (tests, notebooks)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(config_root()), version_base=VERSION_BASE):
        return hydra_compose("explore", overrides=list(overrides), return_hydra_config=hydra_config)


def method_configs(node) -> dict:
    """{name: config} of the selected methods (each with a `_target_`)."""
    if node is None or len(node) == 0:
        raise ValueError("method: no method selected; expected e.g. method=[vista,semantic]")
    out = {}
    for name, config in node.items():
        if not OmegaConf.is_dict(config):
            raise ValueError(f"method.{name}: expected a config with a _target_ "
                             f"(configs/explore/method/{name}.yaml nests it under '{name}:')")
        if "_target_" in config:
            out[str(name)] = config
    if not out:
        raise ValueError(f"method: no selected method has a _target_ (got {list(node)}); expected e.g. "
                         "method=[vista,semantic]")
    return out


def _plain(node) -> dict:
    return json.loads(json.dumps(OmegaConf.to_container(node, resolve=True)))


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
    EpisodeConfig.from_dict(_plain(cfg))


def protocol_key(cfg: DictConfig, device: str) -> dict:
    """What every episode of the run shares (a resume key): scene, query, seed, episode config, device."""
    return {"scene": {"name": cfg.scene.name, "seed": int(cfg.scene_seed), "layout": _plain(cfg.scene.layout)},
            "query": _plain(cfg.query), "seed": int(cfg.seed), "device": device,
            "episode": EpisodeConfig.from_dict(_plain(cfg)).to_dict()}


def episode_dir(out_dir, name: str) -> pathlib.Path:
    return pathlib.Path(out_dir) / name


def resume_decision(previous: dict | None, *, protocol: dict, code: dict, params: dict, force: bool = False,
                    ignore_code: bool = False) -> str | None:
    """None when the episode in `previous` can be kept, else why it reruns."""
    if previous is None:
        return "no earlier result"
    if force:
        return "resume.force=true"
    try:
        validate_results(previous)
    except ValueError as error:
        return f"unreadable earlier result ({error})"
    old = previous.get("code") or {}
    if not old.get("source"):
        return "legacy result (no code version)"
    if not ignore_code and old.get("source") != code.get("source"):
        return f"the code changed ({short(old)} -> {short(code)}; resume.ignore_code=true keeps it)"
    if json.loads(json.dumps(previous.get("protocol"))) != json.loads(json.dumps(protocol)):
        return "the shared protocol changed"
    record = previous["trials"][0]
    if json.loads(json.dumps(record.get("params"))) != json.loads(json.dumps(params)):
        return "its parameters changed"
    return None


def make_scene_of(cfg: DictConfig):
    from vista.sim import make_scene

    return make_scene(str(cfg.scene.name), seed=int(cfg.scene_seed), **_plain(cfg.scene.layout))


def run(cfg: DictConfig, out_dir) -> list[dict]:
    """Run every selected method's episode into `out_dir` (module docstring); returns the records."""
    validate(cfg)
    from vista import device as vista_device
    from vista.explore.mapping import episode_encoders

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    device = vista_device.resolve(cfg.device)
    code = code_version()
    configs = method_configs(cfg.method)
    key = protocol_key(cfg, device)
    write_text(out / "config.yaml", OmegaConf.to_yaml(cfg, resolve=True))
    episode_cfg = EpisodeConfig.from_dict(_plain(cfg))
    todo, records = [], {}
    for name, config in configs.items():
        params = _plain(config)
        previous = load_json(episode_dir(out, name) / "results.json")
        why = resume_decision(previous, protocol=key, code=code, params=params, force=bool(cfg.resume.force),
                              ignore_code=bool(cfg.resume.ignore_code))
        if why is None:
            records[name] = previous["trials"][0]
            log.info("%s: kept the finished episode in %s", name, episode_dir(out, name))
        else:
            if previous is not None:
                log.warning("%s: rerunning (%s)", name, why)
            todo.append((name, config, params))
    scene = make_scene_of(cfg) if todo else None
    label = f"explore {cfg.scene.name} seed {int(cfg.scene_seed)} {cfg.query.target!r}"
    progress = Progress(len(todo) * float(episode_cfg.sim.budget), label)
    encoders = None
    try:
        for name, config, params in todo:
            if encoders is None:
                encoders = episode_encoders(episode_cfg, scene.labels, device)
            method = build_method(name, config, MethodContext(name, int(cfg.seed), device))
            folder = episode_dir(out, name)
            folder.mkdir(parents=True, exist_ok=True)
            logger = None
            if cfg.log.rerun:
                from vista.explore.recording import EpisodeRecording

                logger = EpisodeRecording(folder / "run.rrd", scene, every=int(cfg.log.frames_every),
                                          threshold=episode_cfg.detect.threshold)
            done = progress.done

            def advance(t, base=done):
                progress.done = base
                progress.advance(t)

            try:
                episode = Episode(scene, str(cfg.query.text), method, episode_cfg, int(cfg.seed),
                                  target=str(cfg.query.target), device=device, encoders=encoders, logger=logger,
                                  progress=advance, method_params=params)
                result = episode.run()
            finally:
                if logger is not None:
                    logger.close()
            result.episode = name
            write_episode(folder, result, protocol=key, code=code)
            from vista.explore.plots import plot_trajectory

            plot_trajectory(scene, result.to_dict(), folder / "trajectory.png")
            record = result.to_dict()
            records[name] = record
            progress.done = done + float(episode_cfg.sim.budget)
            outcome = "success" if result.success else result.failure
            ttr = "" if result.ttr is None else f" in {result.ttr:.1f} s"
            progress.note(f"{name}: {outcome}{ttr}, SPL {100 * result.spl:.1f} %, path {result.path_length:.2f} m, "
                          f"real-time x{result.real_time_factor:.2f} ({len(records)}/{len(configs)} methods)")
    finally:
        progress.close()
    ordered = [records[name] for name in configs if name in records]
    table = episode_table(ordered)
    write_text(out / "results.md", table + "\n")
    print(table)
    return ordered
