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


def schemas() -> dict:
    """name -> dataclass: what `register_schemas` stores as `schema/<name>`."""
    from vista.explore.config import CameraConfig, InitConfig, SimConfig, SuccessConfig, TraceConfig
    from vista.online.config import MapConfig
    from vista.plan.baselines import FrontierPlannerConfig, RandomPlannerConfig, RTGuideConfig, SemanticPlannerConfig
    from vista.plan.config import DetectConfig, VistaPlannerConfig
    from vista.plan.config import MapConfig as PlanMapConfig
    from vista.robot.bag.topics import BagTopics
    from vista.semantic.config import SemanticConfig
    from vista.splat.streaming import StreamingConfig
    from vista.splat.trainer import TrainConfig

    return {"map": MapConfig, "train": TrainConfig, "streaming": StreamingConfig, "semantic": SemanticConfig,
            "plan": VistaPlannerConfig, "plan_map": PlanMapConfig, "detect": DetectConfig,
            "rtguide": RTGuideConfig, "semantic_planner": SemanticPlannerConfig, "frontier": FrontierPlannerConfig,
            "random_planner": RandomPlannerConfig, "sim": SimConfig, "init": InitConfig, "camera": CameraConfig,
            "success": SuccessConfig, "trace": TraceConfig, "topics": BagTopics}


@functools.cache
def register_schemas() -> None:
    """Store every schema's defaults (vista.config.defaults_of) as `schema/<name>` in Hydra's
    ConfigStore; once per process."""
    from hydra.core.config_store import ConfigStore

    from vista.config import defaults_of

    store = ConfigStore.instance()
    for name, cls in schemas().items():
        # A baseline's `name` is its key under `method` (the study's MethodContext gives it).
        exclude = ("name",) if name in ("rtguide", "semantic_planner", "frontier", "random_planner") else ()
        store.store(group="schema", name=name, node=defaults_of(cls, exclude))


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
