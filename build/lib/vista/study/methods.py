"""Methods as Hydra `_target_`s: one module and one YAML per method, for any study.

A study's `method` config group holds one YAML per method, each nesting its config under the
method's name (Hydra's pattern for picking several options of one group):

    # configs/method/toy.yaml
    toy:
      _target_: my_package.toy.ToyScorer   # called as ToyScorer(context, **parameters)
      weight: 0.5

`python -m experiments.nbv 'method=[vista,toy]'` then runs both; `method.toy.weight=1` changes a
parameter; `-m method=vista,toy` sweeps them one per job. The study builds each with
`build_method(name, config, context)`: the target is called with the study's `MethodContext`
(name, seed, device and the study's run-time facts) as its first argument and the YAML's
parameters as keywords. A method's parameters are its config (`method_params`), stored with
every trial, so changing one method's parameters reruns that method alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from omegaconf import DictConfig, OmegaConf


@dataclass(frozen=True)
class MethodContext:
    """What a method may know at construction besides its parameters.

    Attributes:
        name: the method's name (its key in the `method` node).
        seed: the trial's seed.
        device: "cpu" / "cuda:0".
    """

    name: str
    seed: int
    device: str

    def generator(self, stream: int) -> np.random.Generator:
        """A numpy Generator for this trial, on a stream of its own (seeded by [seed, stream]),
        so a method's randomness never shifts the training noise or another method's."""
        return np.random.default_rng([int(self.seed), int(stream)])


def method_configs(node: DictConfig | dict, group: str = "method") -> dict[str, DictConfig]:
    """{name: config} of the selected methods; each must carry a `_target_`."""
    if node is None or len(node) == 0:
        raise ValueError(f"{group}: no method selected; expected e.g. {group}=[vista,random]")
    out = {}
    for name, config in node.items():
        if not OmegaConf.is_dict(config):
            raise ValueError(f"{group}.{name}: expected a config with a _target_ (configs/{group}/{name}.yaml nests it under '{name}:')")
        if "_target_" not in config:
            # A preset sizes every method it knows (method.bayesrays.lod); for a method that is
            # not selected that leaves a node without a target, which is not a method.
            continue
        out[str(name)] = config
    if not out:
        raise ValueError(f"{group}: no selected method has a _target_ (got {list(node)}); expected e.g. {group}=[vista,random]")
    return out


def method_params(config: DictConfig) -> dict:
    """A method's config as plain data (target included): the key its trials are stored with."""
    import json

    return json.loads(json.dumps(OmegaConf.to_container(config, resolve=True)))


def build_method(name: str, config: DictConfig, context: MethodContext, group: str = "method"):
    """Instantiate one method: config._target_(context, **parameters)."""
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate

    try:
        return instantiate(config, context, _convert_="all")
    except InstantiationException as error:
        raise ValueError(f"{group}.{name}: could not build {config.get('_target_')!r}: {error}") from error
