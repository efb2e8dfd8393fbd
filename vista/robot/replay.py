"""Replay a ROS 2 bag (MCAP) through the online mapper: splat + semantic field + VoxelMap.

    summary = replay(cfg, out_dir)      # cfg: configs/replay.yaml (python -m experiments.replay bag=PATH)

Frames stream out of the bag (vista.robot.bag) into the episode's online mapper
(vista.online.OnlineMapper: the splat and, with semantics on, the hash-grid semantic field train
as frames arrive); every `map.update_every` frames and at the end it rebuilds its rolling
VoxelMap (configs/map, vista.online.MapConfig) re-centred on the latest camera and sets the
query's relevance on it, and the camera, splat points, occupied voxels and scalars go to the
Rerun recording.

Decisions:
- Pace: `rate: null` appends a frame and trains on it at once (`poll()`), as fast as the
  machine allows, and the same config + seed give the same map on one device; `rate: r` plays
  the bag at r x its recorded rate with the trainer on its background thread (training between
  frames; results depend on the machine's speed, as on a robot).
- The semantic field's box and the map's centre come from the first frame: the first grid's box,
  the map's extent around the first camera with z from `map.z_low` (the world's floor at
  z = 0; null: centred on the camera), grown by `semantic.bounds_margin`; the map then rolls.
- Semantics need an encoder that works on the bag: `label-text` (the offline default) needs
  ground-truth label images (simulator bags: topics.labels plus the "vista.labels" table the
  project's writer stores); without them the field is off, with a warning and the reason in
  results.json. `encoder=clip` (local weights) works on any bag.
- A truncated bag is replayed up to the damage: the map is built from the frames read, and
  results.json says how many messages were read and why it stopped (`bag_error`).
- The planner is optional: with `planner.enabled: true` and a query, VISTA-Plan (vista.plan, configs/plan
  mounted at `planner`) plans once from the last camera on the final map, and every target
  detection (vista.plan.detect_targets, `confirmed` by the planner's detect rule) is reported.
  The robot it plans for is the camera on the floor below it: state (x, y, camera yaw), camera
  height = the camera's z (the world's floor at z = 0, as a ground robot's odom frame has it),
  camera pitch from the pose, limits and radius from `robot_model`.
"""

from __future__ import annotations

import json
import logging
import pathlib
import time

import numpy as np
import torch

from vista.config import to_config

log = logging.getLogger(__name__)


def _encoders(cfg: dict, label_table, has_labels: bool, device: str):
    """(image encoder, text encoder, reason) with (None, None, reason) when semantics are off."""
    from vista.semantic import encoders_from_config

    if not cfg["semantic"]["enabled"]:
        return None, None, "semantic.enabled is false"
    encoder = dict(cfg["encoder"])
    if encoder.get("name") == "label-text":
        if not has_labels:
            return None, None, (f"the bag has no label images on {cfg['topics'].get('labels')!r}: the label-text encoder "
                                "needs ground-truth labels (simulator bags); use encoder=clip with local weights")
        if label_table is None:
            return None, None, "the bag has no 'vista.labels' label table for the label-text encoder"
        label_table = {key: value.get("description") or value["name"] for key, value in label_table.items()}
    image, text = encoders_from_config(encoder, labels=label_table, device=device)
    return image, text, None


def _mapper(cfg: dict, first_frame, label_table, device: str, seed: int):
    """(vista.online OnlineMapper of the replay, the reason the semantic field is off or None)."""
    from vista.online import MapConfig, OnlineMapper
    from vista.semantic import SemanticConfig
    from vista.splat.streaming import StreamingConfig

    options = {k: v for k, v in cfg["map"].items() if k != "update_every"}      # replay's own key
    semantic = {k: v for k, v in cfg["semantic"].items() if k != "enabled"}   # replay's own key
    image, text, semantic_off = _encoders(cfg, label_table, first_frame.labels is not None, device)
    if semantic_off:
        log.warning("replay: semantic field off: %s", semantic_off)
    query = cfg.get("query")
    if query and text is None:
        log.warning("replay: query %r ignored: %s", query, semantic_off)
        query = None
    mapper = OnlineMapper(to_config(MapConfig, options, "map"),
                          to_config(StreamingConfig, cfg["splat"]["streaming"], "splat.streaming"),
                          center=first_frame.c2w[:3, 3].double().numpy(), device=device, seed=seed,
                          semantic=None if image is None else to_config(SemanticConfig, semantic, "semantic"),
                          encoders=None if image is None else (image, text), query=str(query) if query else None)
    return mapper, semantic_off


def _planner_check(cfg: dict) -> None:
    if cfg["planner"]["enabled"] and not cfg.get("query"):
        raise ValueError("planner.enabled: the planner needs a query (query=\"...\") for the semantic gain")
    if cfg["planner"]["enabled"] and not cfg["semantic"]["enabled"]:
        raise ValueError("planner.enabled: the planner needs the semantic field (semantic.enabled=true) for the query's relevance")


def _plan(cfg: dict, mapper, semantic_off, frame, trajectory: np.ndarray, recorder) -> dict:
    """VISTA-Plan's plan from the last camera on the final map, and the target detections."""
    from vista.geometry import c2w_to_pose6
    from vista.plan import PlannerInput, VistaPlanner, VistaPlannerConfig, confirmed, detect_targets
    from vista.sim.robot import RobotModel

    if mapper.query is None or mapper.voxel_map.features is None:
        raise ValueError(f"planner.enabled: no query relevance on the map ({semantic_off or 'no features'})")
    planner_cfg = dict(cfg["planner"])
    planner_cfg.pop("enabled")
    config = to_config(VistaPlannerConfig, planner_cfg, "planner")
    pose = c2w_to_pose6(frame.c2w.double()).numpy()
    if not pose[2] > 0:
        raise ValueError(f"planner.enabled: the camera is at z = {pose[2]:.3f} m; the planner needs it above the floor (z = 0)")
    pitch = float(np.clip(pose[4], -1.5, 1.5))
    robot = RobotModel(camera_height=float(pose[2]), camera_pitch=pitch, **cfg["robot_model"])
    state = np.array([pose[0], pose[1], pose[5]])
    plan = VistaPlanner(config).plan(PlannerInput(state, mapper.voxel_map, robot, replan_index=0, time=frame.timestamp,
                                                  snapshot=mapper.snapshot, visited_xy=trajectory[:, :2]))
    detections = detect_targets(mapper.voxel_map, threshold=config.detect.threshold, view_sectors=config.detect.view_sectors,
                                observed=mapper.observed())
    if recorder is not None:
        from vista.viz.plan import log_plan

        recorder.set_time(time=frame.timestamp)
        log_plan(recorder, plan, state)
    return {"state": state.tolist(), "poses": plan.poses.tolist(), "times": plan.times.tolist(), "score": plan.score,
            "candidates": plan.candidates.count, "c": plan.c, "timings": plan.timings,
            "detections": [{**d.to_dict(), "confirmed": confirmed(d, config.detect)} for d in detections]}


def replay(cfg: dict, out_dir) -> dict:
    """Run the replay of configs/replay.yaml (a plain mapping) and write the outputs into out_dir:
    config.yaml is the caller's; results.json, results.md, topdown.png and run.rrd are written here."""
    from vista import device as vista_device
    from vista.robot.bag import BagReader, BagReadError, BagTopics
    from vista.viz import Recorder, entities

    began = time.perf_counter()
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if cfg.get("bag") is None:
        raise ValueError("bag: expected the path of a ROS 2 bag (.mcap), e.g. python -m experiments.replay bag=run.mcap")
    _planner_check(cfg)
    rate = cfg.get("rate")
    if rate is not None and not float(rate) > 0:
        raise ValueError(f"rate: expected null (as fast as possible) or a positive playback factor, got {rate!r}")
    device = vista_device.resolve(cfg.get("device"))
    seed = int(cfg["seed"])
    reader = BagReader(cfg["bag"], to_config(BagTopics, cfg["topics"], "topics"), downscale=int(cfg["downscale"]))
    recorder = Recorder(out / "run.rrd", application_id="vista-replay") if cfg["rerun"] else None
    every = int(cfg["map"]["update_every"])
    mapper, semantic_off, bag_error, counts, trajectory = None, None, None, {}, []
    started_wall, first_stamp = None, None
    last = None
    try:
        for index, frame in enumerate(reader):
            if mapper is None:
                mapper, semantic_off = _mapper(cfg, frame, reader.label_table, device, seed)
                if rate is not None:
                    mapper.trainer.start()
                started_wall, first_stamp = time.monotonic(), frame.timestamp
            if rate is not None:
                delay = (frame.timestamp - first_stamp) / float(rate) - (time.monotonic() - started_wall)
                if delay > 0:
                    time.sleep(delay)
            mapper.add_frame(frame)
            if rate is None:
                mapper.poll()
            last = frame
            trajectory.append(frame.c2w[:3, 3].numpy())
            if recorder is not None:
                recorder.log_frame(entities.CAMERA, frame, label_table=reader.label_table if index == 0 else None)
                if len(trajectory) > 1:
                    recorder.log_trajectory(entities.TRAJECTORY, np.array(trajectory))
            if (index + 1) % every == 0:
                counts = _update(mapper, frame, recorder)
    except BagReadError as error:
        bag_error = str(error)
        log.warning("replay: %s; mapping the frames read", error)
    finally:
        if mapper is not None and rate is not None:
            mapper.trainer.stop()
    if mapper is None:
        raise ValueError(f"bag: {cfg['bag']!r} gave no frame ({reader.report.summary()})"
                         + (f": {bag_error}" if bag_error else ""))
    if mapper.updates == 0 or counts.get("frames") != len(mapper.dataset):
        counts = _update(mapper, last, recorder)
    plan = _plan(cfg, mapper, semantic_off, last, np.array(trajectory), recorder) if cfg["planner"]["enabled"] else None
    summary = _summary(cfg, mapper, semantic_off, reader, counts, bag_error, device, time.perf_counter() - began, rate)
    summary["plan"] = plan
    if recorder is not None:
        recorder.close()
    (out / "results.json").write_text(json.dumps(summary, indent=2))
    _plot_top_down(out / "topdown.png", mapper, np.array(trajectory), summary)
    rows = [("bag", summary["bag"]), ("frames", f"{summary['frames']} ({reader.report.summary()})"),
            ("gaussians", summary["map"]["gaussians"]), ("occupied voxels", summary["map"]["occupied_voxels"]),
            ("free voxels", summary["map"]["free_voxels"]),
            ("semantic field", "on" if summary["semantic"]["enabled"] else f"off: {summary['semantic']['reason']}"),
            ("query", "none" if summary["query"] is None else
             f"{summary['query']['text']!r}: best voxel {summary['query']['best_voxel']}, relevance {summary['query']['best_relevance']:.3f}"),
            ("plan", "off" if plan is None else f"{len(plan['poses'])} poses to {np.round(plan['poses'][-1][:2], 2).tolist()}, "
             f"score {plan['score']:.3f}, {len(plan['detections'])} detections "
             f"({sum(d['confirmed'] for d in plan['detections'])} confirmed)"),
            ("bag error", summary["bag_error"] or "none"), ("time", f"{summary['seconds']:.1f} s on {device}")]
    (out / "results.md").write_text("| item | value |\n|---|---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows) + "\n")
    return summary


def _update(mapper, frame, recorder) -> dict:
    """Snapshot -> VoxelMap re-centred on the frame's camera -> relevance; returns counts."""
    from vista.map.voxel_map import FREE, OCCUPIED
    from vista.viz import entities

    update = mapper.update(frame.c2w[:3, 3].double().numpy())
    snapshot, classes = update.snapshot, update.voxel_map.classes
    counts = {"gaussians": int(snapshot.means.shape[0]), "occupied_voxels": int((classes == OCCUPIED).sum()),
              "free_voxels": int((classes == FREE).sum()), "frames": mapper.frames}
    if recorder is not None:
        recorder.set_time(time=frame.timestamp)
        recorder.log_points(entities.POINTS, snapshot.means, colors=snapshot.colors, radii=0.01)
        vm = mapper.voxel_map
        occupied = vm.voxel_centers()
        if occupied.shape[0]:
            if mapper.query is not None and vm.features is not None:
                relevance = vm.relevance.clamp(0, 1)[:, None].cpu()
                colors = torch.cat([relevance, torch.zeros_like(relevance), 1 - relevance], 1)
            else:
                colors = vm.colors.cpu()
            recorder.log_points(entities.VOXELS, occupied, colors=colors, radii=0.5 * vm.voxel_size)
        step = mapper.updates
        recorder.log_scalar(f"{entities.METRICS}/gaussians", counts["gaussians"], step)
        recorder.log_scalar(f"{entities.METRICS}/occupied_voxels", int((vm.classes == OCCUPIED).sum()), step)
    return counts


def _plot_top_down(path: pathlib.Path, mapper, trajectory: np.ndarray, summary: dict) -> None:
    """Occupied voxels seen from above (coloured by relevance with a query, else by colour), the
    camera path (blue to red over time) and the query's best voxel."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vm = mapper.voxel_map
    figure, axes = plt.subplots(figsize=(6, 5))
    if vm.num_occupied:
        centres = vm.voxel_centers().cpu().numpy()
        order = np.argsort(centres[:, 2])
        if summary["query"] is not None:
            points = axes.scatter(centres[order, 0], centres[order, 1], c=vm.relevance.cpu().numpy()[order], cmap="magma",
                                  s=6, marker="s", vmin=0, vmax=1)
            figure.colorbar(points, ax=axes, label=f"relevance of {summary['query']['text']!r}")
        else:
            axes.scatter(centres[order, 0], centres[order, 1], c=vm.colors.cpu().numpy()[order].clip(0, 1), s=6, marker="s")
    if len(trajectory):
        axes.scatter(trajectory[:, 0], trajectory[:, 1], c=np.linspace(0, 1, len(trajectory)), cmap="coolwarm", s=12,
                     zorder=3, label="camera path")
        axes.plot(trajectory[:, 0], trajectory[:, 1], color="0.4", lw=0.8, zorder=2)
    if summary.get("plan") is not None:
        poses = np.array(summary["plan"]["poses"])
        axes.plot(poses[:, 0], poses[:, 1], color="lime", lw=2, zorder=4, label="plan")
    if summary["query"] is not None:
        best = summary["query"]["best_voxel"]
        axes.scatter([best[0]], [best[1]], marker="*", s=200, color="lime", edgecolor="k", zorder=4, label="best voxel")
    axes.set_aspect("equal")
    axes.set_xlabel("x (m)")
    axes.set_ylabel("y (m)")
    axes.set_title(f"{summary['frames']} frames, {summary['map']['occupied_voxels']} occupied voxels")
    axes.legend(loc="best", fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _summary(cfg, mapper, semantic_off, reader, counts, bag_error, device, seconds, rate) -> dict:
    vm = mapper.voxel_map
    query = None
    if mapper.query is not None and vm.features is not None and vm.num_occupied:
        relevance = vm.relevance.cpu()
        best = int(relevance.argmax())
        query = {"text": mapper.query.text, "best_voxel": [round(float(v), 3) for v in vm.voxel_centers()[best].cpu()],
                 "best_relevance": float(relevance[best]), "mean_relevance": float(relevance.mean())}
    return {
        "bag": str(cfg["bag"]),
        "topics": dict(cfg["topics"]),
        "frames": len(mapper.dataset),
        "report": reader.report.to_dict(),
        "bag_error": bag_error,
        "map": {key: counts[key] for key in ("gaussians", "occupied_voxels", "free_voxels")},
        "splat_steps": mapper.trainer.step_count,
        "semantic": {"enabled": semantic_off is None, "reason": semantic_off},
        "query": query,
        "rate": rate,
        "device": device,
        "seconds": seconds,
    }
