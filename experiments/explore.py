"""Closed-loop open-vocabulary object search (paper Sec. V-B, Table I, in simulation).

    python -m experiments.explore                                   # all methods, one seed, small scene (CPU)
    python -m experiments.explore scene=hard 'method=[vista,semantic]'
    python -m experiments.explore query.text="something to climb up"
    python -m experiments.explore -m hydra/launcher=joblib seed=0,1,2 scene=easy,hard   # a sweep, side by side
    python -m experiments.explore +preset=paper                     # the paper-sized setting (one GPU)
    python -m experiments.explore report outputs/explore/sweep      # SR [Wilson], TTR, SPL: report.md, sr.png
    python -m experiments.explore --help                            # the config (configs/explore/explore.yaml)

Writes per method <run dir>/<method>/results.json, results.md, trajectory.png, run.rrd and the
run's results.md (printed). The study is `vista.study.explore.run`, the report
`vista.study.explore.write_report`; the protocol and its decisions are in docs/explore.md.
"""

from __future__ import annotations

import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig

from vista.study.configs import VERSION_BASE
from vista.study.explore.study import config_root


@hydra.main(version_base=VERSION_BASE, config_path=str(config_root()), config_name="explore")
def main(cfg: DictConfig) -> None:
    from vista.study.explore import run

    run(cfg, HydraConfig.get().runtime.output_dir)


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "report":
        from vista.study.explore.report import main as report

        report(sys.argv[2:])
    else:
        sys.exit(main())
