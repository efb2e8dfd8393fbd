"""The NBV study's config: checks before any work, run-directory tags, the resume key.

The parameters themselves live in configs/nbv.yaml and its groups (dataset, scene, method, splat,
preset); this module only reads them.
"""

from __future__ import annotations

import pathlib

from omegaconf import DictConfig, OmegaConf

from vista.study.methods import method_configs
from vista.study.resume import plain

DATASET_KINDS = ("sim", "blender", "nerfstudio")
PROTOCOL_INTEGERS = ("initial_views", "iterations", "rounds", "views_per_round", "eval_every")


def _given(value) -> bool:
    return value not in (None, "", "None", "null")


def dataset_tag(kind, scene=None, path=None, scene_seed=0) -> str:
    """Directory tag of a trial's data: sim_<scene>_<scene seed>, or <kind>_<folder name>."""
    if str(kind) == "sim":
        return f"sim_{scene}_{scene_seed}"
    return f"{kind}_{pathlib.Path(str(path)).name}" if _given(path) else str(kind)


def methods_tag(methods) -> str:
    """Directory tag of the methods a run compares: their names joined by '+'."""
    return "+".join(str(name) for name, node in methods.items() if "_target_" in node)


for _name, _fn in (("vista_tag", dataset_tag), ("vista_methods", methods_tag)):
    if not OmegaConf.has_resolver(_name):
        OmegaConf.register_new_resolver(_name, _fn)


def dataset_kind(cfg: DictConfig) -> str:
    kind = cfg.dataset.get("kind")
    if kind not in DATASET_KINDS:
        raise ValueError(f"dataset.kind: expected one of {list(DATASET_KINDS)}, got {kind!r}")
    return str(kind)


def dataset_path(cfg: DictConfig) -> str | None:
    path = cfg.dataset.get("path")
    return str(path) if _given(path) else None


def validate(cfg: DictConfig) -> None:
    """Raise ValueError / FileNotFoundError for a config that cannot run (before any work)."""
    method_configs(cfg.method)
    if not isinstance(cfg.seed, int) or isinstance(cfg.seed, bool) or cfg.seed < 0:
        raise ValueError(f"seed: expected an integer >= 0, got {cfg.seed!r}")
    kind = dataset_kind(cfg)
    p = cfg.protocol
    for key in PROTOCOL_INTEGERS:
        value = p[key]
        minimum = 0 if key == "rounds" else 1
        if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
            raise ValueError(f"protocol.{key}: expected an integer >= {minimum}, got {value!r}")
    if p.initial not in ("random", "spread", "first"):
        raise ValueError(f"protocol.initial: expected 'random', 'spread' or 'first', got {p.initial!r}")
    c = cfg.coverage
    if not isinstance(c.resolution, int) or isinstance(c.resolution, bool) or c.resolution < 1:
        raise ValueError(f"coverage.resolution: expected an integer >= 1, got {c.resolution!r}")
    if isinstance(c.min_opacity, bool) or not isinstance(c.min_opacity, (int, float)) or not 0 <= c.min_opacity <= 1:
        raise ValueError(f"coverage.min_opacity: expected a number in [0, 1], got {c.min_opacity!r}")
    if not isinstance(c.scene_bounds, bool):
        raise ValueError(f"coverage.scene_bounds: expected true or false, got {c.scene_bounds!r}")
    if kind != "sim":
        path = dataset_path(cfg)
        if path is None:
            example = "lego" if kind == "blender" else "fox"
            raise ValueError(f"dataset.path: dataset={kind} needs dataset.path=<folder> (e.g. ../shared/data/{example})")
        if not pathlib.Path(path).exists():
            raise FileNotFoundError(f"dataset.path: data folder {path!r} does not exist")


def protocol_key(cfg: DictConfig, device: str) -> dict:
    """What every method's numbers depend on (compared on resume; each method's own parameters
    are its trial's `params`; the coverage map is every trial's yardstick). The scene counts only
    for simulated data."""
    keys = ["seed", "data", "protocol", "splat", "dataset", "coverage", "lpips"] + (["scene"] if dataset_kind(cfg) == "sim" else [])
    out = {k: OmegaConf.to_container(cfg[k], resolve=True) if OmegaConf.is_config(cfg[k]) else cfg[k] for k in keys}
    out["device"] = device  # numbers are reproducible per device only
    return plain(out)


def plain_config(cfg: DictConfig) -> DictConfig:
    """The run's config without Hydra's own node (what config.yaml holds)."""
    return OmegaConf.masked_copy(cfg, [k for k in cfg if k != "hydra"])
