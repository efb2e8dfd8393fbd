"""Render a scripted capture of a simulated scene and write it as a nerfstudio folder.

    python -m experiments.capture scene=default seed=0 out=DIR
    python -m experiments.capture scene=hard scene.layout.target=sofa scene.layout.distance=medium
    python -m experiments.capture --help

Writes into `out` (default: the Hydra run directory):
    transforms.json, images/, depth/ (16-bit mm), labels/, labels.json   (vista.data.save_nerfstudio)
    scene.json      the scene's parameters and seed (vista.sim.Scene.load regenerates it)
    capture.mcap    the same frames as a ROS 2 bag (bag.enabled; vista.robot.bag topics, labels
                    and the label table included), replayed by `python -m experiments.replay bag=...`
    run.rrd         Rerun recording: scene mesh, the capture cameras with images, the trajectory
    config.yaml, results.json, results.md   the configuration and a summary
"""

from __future__ import annotations

import json
import pathlib
import time

import hydra
from omegaconf import DictConfig, OmegaConf

from vista.study.configs import VERSION_BASE, config_dir


def _mesh_colours(scene):
    """Per-vertex colour of the scene mesh: each triangle's material colour (vertices are not shared
    between primitives, so a vertex has one material)."""
    import numpy as np

    colours = np.array([m.color_a for m in scene.materials], dtype=np.float32)[scene.face_materials.numpy()]
    out = np.zeros((len(scene.vertices), 3), dtype=np.float32)
    out[scene.faces.numpy().reshape(-1)] = np.repeat(colours, 3, axis=0)
    return out


def run(cfg: DictConfig, out_dir: str | pathlib.Path) -> dict:
    """Generate the scene, render the capture, write everything into out_dir; returns the summary."""
    from vista import device as vista_device
    from vista.data import save_nerfstudio
    from vista.sim import DepthSensorModel, capture_frames, make_scene

    began = time.perf_counter()
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    device = vista_device.resolve(cfg.device)
    layout = OmegaConf.to_container(cfg.scene.get("layout") or {}, resolve=True)
    scene = make_scene(str(cfg.scene.name), seed=int(cfg.seed), **layout)
    generated = time.perf_counter()
    sensor = None
    if cfg.depth_sensor.enabled:
        sensor = DepthSensorModel(float(cfg.depth_sensor.noise_std_per_m), float(cfg.depth_sensor.dropout),
                                  float(cfg.depth_sensor.max_range), int(cfg.depth_sensor.seed))
    c = cfg.capture
    frames = capture_frames(scene, num_frames=int(c.num_frames), width=int(c.width), height=int(c.height),
                            fov_deg=float(c.fov_deg), seed=int(cfg.seed), device=device, depth_sensor=sensor)
    rendered = time.perf_counter()
    save_nerfstudio(frames, out, label_table=scene.labels)
    scene.save(out / "scene.json")
    (out / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    bag = None
    if cfg.bag.enabled:
        from vista.config import to_config
        from vista.robot.bag import BagTopics, write_bag

        bag = write_bag(out / str(cfg.bag.file), frames, to_config(BagTopics, cfg.bag.topics, "bag.topics"),
                        label_table=scene.labels, depth_encoding=str(cfg.bag.depth_encoding))
    if cfg.rerun:
        _record(out / "run.rrd", scene, frames)
    target = scene.target
    summary = {
        "scene": scene.name,
        "seed": int(cfg.seed),
        "device": device,
        "frames": len(frames),
        "width": int(c.width),
        "height": int(c.height),
        "triangles": int(scene.faces.shape[0]),
        "objects": len(scene.objects),
        "target": {"name": target.name, "label_id": target.label_id, "position": list(target.position),
                   "distance_class": target.distance_class, "path_distance": target.path_distance,
                   "visible_fraction": target.visible_fraction},
        "start_state": scene.start_state.tolist(),
        "seconds": {"generate": generated - began, "render": rendered - generated,
                    "total": time.perf_counter() - began},
        "out": str(out.resolve()),
        "bag": None if bag is None else str(bag.resolve()),
    }
    (out / "results.json").write_text(json.dumps(summary, indent=2))
    rows = [("scene", f"{scene.name} (seed {cfg.seed})"), ("frames", f"{len(frames)} at {c.width}x{c.height}"),
            ("triangles", summary["triangles"]), ("objects", summary["objects"]),
            ("target", f"{target.name}, {target.distance_class}, path {target.path_distance:.2f} m, "
                       f"visible from start {target.visible_fraction:.0%}"),
            ("render time", f"{summary['seconds']['render']:.2f} s on {device}")]
    (out / "results.md").write_text("| item | value |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows) + "\n")
    return summary


def _record(path: pathlib.Path, scene, frames) -> None:
    import torch

    from vista.viz import Recorder, entities

    with Recorder(path, application_id="vista-capture") as recorder:
        recorder.log_mesh(entities.SCENE, scene.vertices, scene.faces, _mesh_colours(scene))
        recorder.log_points("world/target", torch.tensor([scene.target.position]), colors=[0.1, 1.0, 0.1],
                            radii=0.15, static=True)
        for index, frame in enumerate(frames):
            recorder.log_camera(entities.CAMERA, frame.K, frame.c2w, frame.width, frame.height, rgb=frame.rgb,
                                depth=frame.depth, labels=frame.labels,
                                label_table=scene.labels if index == 0 else None, time=frame.timestamp)
            positions = torch.stack([f.c2w[:3, 3] for f in frames[:index + 1]])
            if index > 0:
                recorder.log_trajectory(entities.TRAJECTORY, positions)


@hydra.main(config_path=str(config_dir()), config_name="capture", version_base=VERSION_BASE)
def main(cfg: DictConfig) -> None:
    from hydra.core.hydra_config import HydraConfig

    out = cfg.out if cfg.out is not None else HydraConfig.get().runtime.output_dir
    summary = run(cfg, out)
    target = summary["target"]
    print(f"capture: scene {summary['scene']!r} seed {summary['seed']}: {summary['frames']} frames "
          f"{summary['width']}x{summary['height']} on {summary['device']} in {summary['seconds']['total']:.1f} s")
    print(f"capture: target {target['name']!r} ({target['distance_class']}, path {target['path_distance']:.2f} m, "
          f"visible from start {target['visible_fraction']:.0%}); {summary['triangles']} triangles")
    print(f"capture: wrote {summary['out']} (transforms.json, images/, depth/, labels/, scene.json, run.rrd"
          + (", capture.mcap)" if summary["bag"] else ")"))


if __name__ == "__main__":
    main()
