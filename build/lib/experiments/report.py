"""Aggregate a folder of next-best-view results: mean +- std over seeds, paired differences.

    python -m experiments.report outputs/nbv/sweep               # writes report.md, report_psnr.png there
    python -m experiments.report dir=outputs/nbv/sweep out=elsewhere interval=bootstrap
    python -m experiments.report --help                          # the config (configs/report.yaml)

A first argument without '=' is the folder (`dir=`). The aggregation is `vista.study.nbv.report`.
"""

from __future__ import annotations

import sys

import hydra
from omegaconf import DictConfig

from vista.study.configs import VERSION_BASE, config_dir


@hydra.main(version_base=VERSION_BASE, config_path=str(config_dir()), config_name="report")
def main(cfg: DictConfig) -> None:
    from vista.study.nbv.report import write_report

    if cfg.dir is None:
        raise ValueError("dir: expected the folder holding results.json files: python -m experiments.report DIR")
    print(write_report(cfg.dir, cfg.out, treatment=cfg.treatment, interval_method=cfg.interval, level=float(cfg.level)))


def _positional_dir(argv: list[str]) -> list[str]:
    """`report DIR ...` -> `report dir=DIR ...` (Hydra takes key=value overrides only)."""
    if len(argv) > 1 and "=" not in argv[1] and not argv[1].startswith("-"):
        return [argv[0], f"dir={argv[1]}", *argv[2:]]
    return argv


if __name__ == "__main__":
    sys.argv = _positional_dir(sys.argv)
    sys.exit(main())
