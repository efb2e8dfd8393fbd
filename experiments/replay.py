"""Replay a ROS 2 bag (MCAP) through the online mapper and log it to Rerun.

    python -m experiments.replay bag=run.mcap
    python -m experiments.replay bag=run.mcap query="a place to sit" rate=1.0
    python -m experiments.replay --help

Writes into `out` (default: the Hydra run directory): config.yaml, results.json (frames, drops,
map sizes, semantic field on/off and why, the query's best voxel), results.md, topdown.png
(occupied voxels from above, the camera path, the best voxel) and run.rrd.
The machinery is vista.robot.replay; topics and decisions are in docs/robot.md.
"""

from __future__ import annotations

import pathlib

import hydra
from omegaconf import DictConfig, OmegaConf

from vista.study.configs import VERSION_BASE, config_dir  # config_dir() also registers the schemas


def run(cfg: DictConfig, out_dir) -> dict:
    from vista.robot.replay import replay

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    plain = OmegaConf.to_container(cfg, resolve=True)
    plain.pop("hydra", None)
    return replay(plain, out)


@hydra.main(config_path=str(config_dir()), config_name="replay", version_base=VERSION_BASE)
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    out = cfg.out if cfg.out is not None else HydraConfig.get().runtime.output_dir
    summary = run(cfg, out)
    print(f"replay: {summary['frames']} frames from {summary['bag']} in {summary['seconds']:.1f} s on {summary['device']}; "
          f"{summary['map']['gaussians']} Gaussians, {summary['map']['occupied_voxels']} occupied voxels")
    if summary["query"] is not None:
        q = summary["query"]
        print(f"replay: query {q['text']!r}: best voxel {q['best_voxel']} (relevance {q['best_relevance']:.3f})")
    if summary["bag_error"]:
        print(f"replay: the bag is damaged: {summary['bag_error']}")
    print(f"replay: wrote {out} (config.yaml, results.json, results.md, topdown.png, run.rrd)")


if __name__ == "__main__":
    main()
