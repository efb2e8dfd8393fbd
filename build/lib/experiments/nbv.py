"""Next-best-view study (paper Sec. V-A): VISTA's gain against FisherRF, Bayes' Rays, random, uniform.

    python -m experiments.nbv                                    # sim default scene, every method
    python -m experiments.nbv dataset=blender dataset.path=../shared/data/lego
    python -m experiments.nbv dataset=nerfstudio dataset.path=../shared/data/fox
    python -m experiments.nbv 'method=[vista,random]' method.vista.tie_break=index
    python -m experiments.nbv -m seed=0,1,2 scene=default,easy,hard      # a sweep, one job at a time
    python -m experiments.nbv -m hydra/launcher=joblib seed=0,1,2       # jobs side by side
    python -m experiments.nbv -m hydra/launcher=slurm seed=0,1,2        # on a SLURM cluster (docs/sweeps.md)
    python -m experiments.nbv +preset=paper                      # the paper-sized protocol (GPU)
    python -m experiments.nbv +preset=long                       # the paper's horizon: 50k iterations (GPU)
    python -m experiments.nbv 'method=[vista,vista-batch]'       # beside VISTA its batch-aware option
    python -m experiments.report outputs/nbv/sweep               # mean +- std and paired statistics

Writes config.yaml, results.json, results.md, psnr.png, run.rrd and splat_<method>.ply / .pt
into the Hydra run directory. The study is `vista.study.nbv.run`; its protocol and decisions are
in docs/nbv.md, and a new method is one module plus configs/method/<name>.yaml.
"""

from __future__ import annotations

import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from vista.study.configs import VERSION_BASE, config_dir
from vista.study.nbv import config as _resolvers  # noqa: F401  (registers the run-directory tags)


@hydra.main(version_base=VERSION_BASE, config_path=str(config_dir()), config_name="nbv")
def main(cfg: DictConfig) -> None:
    from vista.study.nbv import run

    run(cfg, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    sys.exit(main())
