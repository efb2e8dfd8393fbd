"""Methods as Hydra _target_s: a new method is one module plus one YAML; the YAMLs start from their schemas."""

from __future__ import annotations

import textwrap

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from vista.study.configs import compose, config_dir, group_options
from vista.study.nbv import methods as nbv_methods
from vista.study.nbv import run

TOY_MODULE = '''
import torch

from vista.score.base import Scorer


class ToyScorer(Scorer):
    """Prefers candidates far along +x (a rule simple enough to check by hand)."""

    name = "toy"

    def __init__(self, context, weight=1.0):
        self.weight = float(weight)

    def score(self, state, candidates):
        return self.weight * candidates.c2w[:, 0, 3]
'''

TOY_YAML = """
toy:
  _target_: toy_method.ToyScorer
  weight: 2.0
"""


def test_a_new_method_is_one_module_and_one_yaml(tmp_path, monkeypatch):
    (tmp_path / "toy_method.py").write_text(TOY_MODULE)
    (tmp_path / "configs" / "method").mkdir(parents=True)
    (tmp_path / "configs" / "method" / "toy.yaml").write_text(TOY_YAML)
    monkeypatch.syspath_prepend(str(tmp_path))
    cfg = compose("nbv", ["+preset=tiny", "device=cpu", "log.rerun=false", "log.splat=false",
                          f"hydra.searchpath=[file://{tmp_path / 'configs'}]", "method=[vista,toy]"])
    data = run(cfg, tmp_path / "out")
    assert [t["method"] for t in data["trials"]] == ["vista", "toy"]
    toy = data["trials"][1]
    assert toy["params"] == {"_target_": "toy_method.ToyScorer", "weight": 2.0}
    # Reference: the k remaining pool views with the largest camera x.
    from vista.study.nbv.views import load_views

    pool = load_views(cfg, "cpu").pool
    remaining = [i for i in range(len(pool)) if i not in toy["initial_views"]]
    x = np.array([float(pool[i].c2w[0, 3]) for i in remaining])
    expected = [remaining[i] for i in np.argsort(-x, kind="stable")[: cfg.protocol.views_per_round]]
    assert toy["rounds"][0]["selected"] == expected
    assert toy["evaluations"][0] == data["trials"][0]["evaluations"][0]  # the shared initial phase


def test_method_yamls_start_from_their_schemas():
    """Each method's parameters are its dataclass's fields (schema/nbv_<name>); a field that is a
    scorer's keyword defaults to the scorer's own default, and the YAMLs change only sizes."""
    from vista.config import defaults_of
    from vista.score.bayesrays import BayesRaysScorer
    from vista.score.fisherrf import FisherRFScorer
    from vista.score.simple import UniformScorer
    from vista.score.vista_gain import VistaScorer

    assert group_options("method") == ["bayesrays", "fisherrf", "random", "uniform", "vista", "vista-batch"]
    schemas = {"vista": nbv_methods.VistaMethod, "fisherrf": nbv_methods.FisherRFMethod,
               "bayesrays": nbv_methods.BayesRaysMethod, "uniform": nbv_methods.UniformMethod}
    sizes = {"vista": {"resolution": 32}, "bayesrays": {"lod": 5}, "fisherrf": {}, "uniform": {}}
    cfg = compose("nbv", ["method=[vista,fisherrf,bayesrays,uniform,random]"], hydra_config=False)
    composed = OmegaConf.to_container(cfg.method, resolve=True)
    for name, schema in schemas.items():
        assert composed[name] == {"_target_": f"vista.study.nbv.methods.{name}", **defaults_of(schema), **sizes[name]}
    assert composed["random"] == {"_target_": "vista.study.nbv.methods.random"}
    # The schema's defaults are the scorers' (built with no parameters, each target gives the library's scorer).
    context = nbv_methods.NBVContext("m", 0, "cpu")
    vista, library = nbv_methods.vista(context), VistaScorer()
    assert (vista.resolution, vista.min_opacity, vista.batch_aware) == (library.resolution, library.min_opacity, False)
    assert vista.tie_break is not None  # random ties by default
    assert nbv_methods.fisherrf(context).params == FisherRFScorer().params
    assert nbv_methods.fisherrf(context).damping == FisherRFScorer().damping
    assert nbv_methods.bayesrays(context).lod == BayesRaysScorer().lod
    assert nbv_methods.uniform(context).angle_weight == UniformScorer().angle_weight


@pytest.mark.parametrize("target, params, message", [
    ("vista", {"resolution": "big"}, r"^method\.m\.resolution: expected an int, got 'big' \(str\)$"),
    ("vista", {"tie_break": "first"}, r"^method\.m\.tie_break: expected one of \['random', 'index'\], got 'first'"),
    ("vista", {"padding": 0.1}, r"^method\.m: unknown keys method\.m\.padding; VistaMethod has"),
    ("fisherrf", {"params": "means"}, r"^method\.m\.params: expected a list"),
    ("fisherrf", {"damping": None}, r"^method\.m\.damping: expected a number, got null$"),
    ("bayesrays", {"lod": 5.0}, r"^method\.m\.lod: expected an int, got 5\.0 \(float\)$"),
    ("uniform", {"angle": 1.0}, r"^method\.m: unknown keys method\.m\.angle; UniformMethod has"),
])
def test_bad_method_parameters_name_the_key(target, params, message):
    from vista.config import ConfigError

    with pytest.raises(ConfigError, match=message):
        getattr(nbv_methods, target)(nbv_methods.NBVContext("m", 0, "cpu"), **params)
    # Through the study's builder the message survives Hydra's instantiation error.
    from vista.study.methods import build_method

    with pytest.raises(ValueError, match=r"method\.m"):
        build_method("m", OmegaConf.create({"_target_": f"vista.study.nbv.methods.{target}", **params}),
                     nbv_methods.NBVContext("m", 0, "cpu"))


def test_vista_batch_is_vista_with_the_batch_aware_gain():
    # Alone its fallbacks (the values after the comma) are vista's composed values.
    vista = OmegaConf.to_container(compose("nbv", ["method=[vista]"], hydra_config=False).method.vista, resolve=True)
    alone = compose("nbv", ["method=[vista-batch]"], hydra_config=False).method
    assert OmegaConf.to_container(alone, resolve=True) == {"vista-batch": dict(vista, batch_aware=True)}
    # Beside vista it follows vista's values (and a preset's size of them): one grid for both rules.
    cfg = compose("nbv", ["+preset=paper", "method=[vista,vista-batch]", "method.vista.min_opacity=0.2"], hydra_config=False)
    both = OmegaConf.to_container(cfg.method, resolve=True)
    assert both["vista-batch"] == dict(both["vista"], batch_aware=True) and both["vista"]["resolution"] == 128
    assert both["vista"]["min_opacity"] == 0.2
    built = nbv_methods.vista(nbv_methods.NBVContext("vista-batch", 0, "cpu"), **{k: v for k, v in both["vista-batch"].items() if k != "_target_"})
    assert built.batch_aware and built.resolution == 128
    with pytest.raises(ValueError, match="method.vista-batch: greedy and batch_aware"):
        nbv_methods.vista(nbv_methods.NBVContext("vista-batch", 0, "cpu"), greedy=True, batch_aware=True)


def test_presets_size_methods_that_are_not_selected():
    # +preset=paper sizes VISTA and Bayes' Rays; with only VISTA selected the Bayes' Rays size is no method.
    cfg = compose("nbv", ["+preset=paper", "method=[vista]"])
    assert list(cfg.method) == ["vista", "bayesrays"] and cfg.method.vista.resolution == 128
    from vista.study.methods import method_configs

    assert list(method_configs(cfg.method)) == ["vista"]
    assert cfg.hydra.run.dir.endswith("sim_default_0/vista/seed0")
    with pytest.raises(ValueError, match="no method selected"):
        method_configs(OmegaConf.create({}))


def test_instantiated_methods_are_scorers_with_their_streams():
    from vista.score.base import Scorer
    from vista.study.methods import build_method, method_configs

    cfg = compose("nbv", ["device=cpu"])
    context = nbv_methods.NBVContext("x", 3, "cpu", None)
    built = {name: build_method(name, c, context) for name, c in method_configs(cfg.method).items()}
    assert all(isinstance(s, Scorer) for s in built.values())
    # random: the [seed, 7919] stream; VISTA ties: [seed, 104729].
    assert built["random"].rng.random() == np.random.default_rng([3, 7919]).random()
    assert np.array_equal(built["vista"].tie_break.permutation(9), np.random.default_rng([3, 104729]).permutation(9))
    assert built["fisherrf"].damping == cfg.method.fisherrf.damping and built["bayesrays"].lod == cfg.method.bayesrays.lod
    assert torch.is_tensor(torch.zeros(1))  # torch imported lazily by the targets


def test_config_keys_have_one_home():
    cfg = compose("nbv", [])
    assert "path" not in cfg and "dataset_kind" not in cfg and "scorers" not in cfg
    for name in group_options("dataset"):
        node = OmegaConf.load(config_dir() / "dataset" / f"{name}.yaml")
        assert "split" not in node and "downscale" not in node, name  # the study picks splits; sizes live in data
    assert OmegaConf.load(config_dir() / "dataset" / "sim.yaml") == OmegaConf.create({"kind": "sim"})
    assert "scorer" not in OmegaConf.load(config_dir() / "map" / "default.yaml")
    text = textwrap.dedent((config_dir() / "nbv.yaml").read_text())
    assert "launcher" not in text  # the sweep launcher is chosen per sweep (hydra/launcher=...)
