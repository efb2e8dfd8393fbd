"""Where the Hydra configs are, and what a config group offers.

    from vista.study.configs import config_dir, compose, group_options
    cfg = compose("nbv", ["+preset=tiny", "method=[vista,random]"])   # as the entry point would
    group_options("method")                                          # ["bayesrays", "fisherrf", ...]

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


@functools.cache
def config_dir() -> pathlib.Path:
    """The folder holding nbv.yaml and the config groups (checkout first, then the installed copy)."""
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
