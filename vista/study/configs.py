"""Where the Hydra configs are, what a config group offers, and the schemas they start from.

    from vista.study.configs import config_dir, compose, group_options
    cfg = compose("nbv", ["+preset=tiny", "method=[vista,random]"])   # as the entry point would
    group_options("method")                                          # ["bayesrays", "fisherrf", ...]

The dataclasses are the schema (vista.config): `register_schemas` stores each one's defaults in
Hydra's ConfigStore as `schema/<name>` (`schemas()`), and a YAML starts a group from it in its
defaults list (`- /schema/map@_here_`, `- /schema/train@train`), then holds only what it changes.
`config_dir()` registers them, so every entry point and `compose` sees them.

The configs live at the top of the repository (`configs/`); a wheel installs the same files as
the package `vista_configs` (setup.py maps the folder), so `python -m experiments.nbv` works from
a checkout and from a non-editable install alike. A checkout's folder wins when both exist, so a
worktree always runs its own configs.
"""

from __future__ import annotations

import functools
import importlib.resources
import pathlib

# Every entry point and test composes with the same Hydra version semantics.
VERSION_BASE = "1.3"


# Where an EpisodeConfig field sits in the composed explore config where that is not the root
# under the field's own name (vista.study.explore.episode_config picks the fields from there).
EPISODE_KEYS = {"planning_margin": "planning.margin", "streaming": "splat.streaming"}
# EpisodeConfig's own values, which no group of their own supplies: schema/episode holds their
# defaults at their keys (the other fields come from configs/map, splat, semantic, encoder and
# the schemas sim, init, camera, detect, success, trace).
EPISODE_OWN = ("planning_margin", "detect_band", "text_cache", "perception")
# The explore baselines' `name` is their key under `method` (the study's MethodContext gives it).
_NAMED = ("rtguide", "semantic_planner", "frontier", "random_planner")


def schemas() -> dict:
    """name -> dataclass: what `register_schemas` stores as `schema/<name>` (with `schema/episode`,
    EpisodeConfig's own values; see `schema_nodes`)."""
    from vista.explore.config import CameraConfig, InitConfig, SimConfig, SuccessConfig, TraceConfig
    from vista.online.config import MapConfig
    from vista.plan.baselines import FrontierPlannerConfig, RandomPlannerConfig, RTGuideConfig, SemanticPlannerConfig
    from vista.plan.config import DetectConfig, VistaPlannerConfig
    from vista.plan.config import MapConfig as PlanMapConfig
    from vista.robot.bag.topics import BagTopics
    from vista.robot.factory import MavlinkRobotConfig, SimRobotConfig, SpotRobotConfig
    from vista.semantic.config import SemanticConfig
    from vista.splat.streaming import StreamingConfig
    from vista.splat.trainer import TrainConfig
    from vista.study.nbv.methods import BayesRaysMethod, FisherRFMethod, UniformMethod, VistaMethod

    return {"map": MapConfig, "train": TrainConfig, "streaming": StreamingConfig, "semantic": SemanticConfig,
            "plan": VistaPlannerConfig, "plan_map": PlanMapConfig, "detect": DetectConfig,
            "rtguide": RTGuideConfig, "semantic_planner": SemanticPlannerConfig, "frontier": FrontierPlannerConfig,
            "random_planner": RandomPlannerConfig, "sim": SimConfig, "init": InitConfig, "camera": CameraConfig,
            "success": SuccessConfig, "trace": TraceConfig, "topics": BagTopics,
            "robot_sim": SimRobotConfig, "robot_mavlink": MavlinkRobotConfig, "robot_spot": SpotRobotConfig,
            "nbv_vista": VistaMethod, "nbv_fisherrf": FisherRFMethod, "nbv_bayesrays": BayesRaysMethod,
            "nbv_uniform": UniformMethod}


def episode_defaults() -> dict:
    """EpisodeConfig's own values (EPISODE_OWN) at their keys in the explore config: schema/episode."""
    from vista.config import defaults_of
    from vista.explore.config import EpisodeConfig

    defaults, node = defaults_of(EpisodeConfig), {}
    for name in EPISODE_OWN:
        *parents, leaf = EPISODE_KEYS.get(name, name).split(".")
        where = node
        for key in parents:
            where = where.setdefault(key, {})
        where[leaf] = defaults[name]
    return node


def schema_nodes() -> dict:
    """name -> the plain node `register_schemas` stores as `schema/<name>`."""
    from vista.config import defaults_of

    nodes = {name: defaults_of(cls, ("name",) if name in _NAMED else ()) for name, cls in schemas().items()}
    nodes["episode"] = episode_defaults()
    return nodes


@functools.cache
def register_schemas() -> None:
    """Store every schema's defaults (vista.config.defaults_of) as `schema/<name>` in Hydra's
    ConfigStore; once per process."""
    from hydra.core.config_store import ConfigStore

    store = ConfigStore.instance()
    for name, node in schema_nodes().items():
        store.store(group="schema", name=name, node=node)


@functools.cache
def config_dir() -> pathlib.Path:
    """The folder holding nbv.yaml and the config groups (checkout first, then the installed copy);
    registers the schemas the configs start from."""
    register_schemas()
    checkout = pathlib.Path(__file__).resolve().parents[2] / "configs"
    if (checkout / "nbv.yaml").is_file():
        return checkout
    try:
        installed = pathlib.Path(str(importlib.resources.files("vista_configs")))
    except ModuleNotFoundError:
        installed = None
    if installed is not None and (installed / "nbv.yaml").is_file():
        return installed
    raise FileNotFoundError(f"configs: neither {checkout} nor an installed vista_configs package holds nbv.yaml")


def compose(config_name: str, overrides: list[str] | tuple[str, ...] = (), *, hydra_config: bool = True):
    """The config `config_name` with `overrides`, composed as the entry point composes it
    (with the `hydra` node when `hydra_config`, which the run-directory tags need)."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    with initialize_config_dir(config_dir=str(config_dir()), version_base=VERSION_BASE):
        return hydra_compose(config_name, overrides=list(overrides), return_hydra_config=hydra_config)


def group_options(group: str) -> list[str]:
    """The options of a config group (the YAML files of configs/<group>/), sorted."""
    folder = config_dir() / group
    if not folder.is_dir():
        raise ValueError(f"group: no config group {group!r} under {config_dir()}")
    return sorted(p.stem for p in folder.glob("*.yaml"))
