"""The observed-relevance halo at depth edges (docs/explore.md, "Where the search lost the target",
item 8), reproduced without splat training: two small hand-built scenes, frames rendered at the
explore CPU default camera (64 x 48, 70 degrees), encoded by the explore encoder (label-text,
4-pixel patches, object_weight 3, the cached MiniLM text embeddings) and fed to the online
mapper's observation path (`OnlineMapper.add_frame` -> `_observe` -> ObservedRelevance).

    python -m benchmarks.observed_halo --seeds 100 101    # the table below (about 40 s a seed, one CPU core)

Scenes: (a) a wall at x = 4 m with a 1.2 m door (door-frame posts) and a sofa about 2 m behind
it, seen through the door from camera poses in the start room (an initialisation turn and a few
approaches); (b) an A-frame ladder 0.5 m in front of a wall, seen from 1, 2, 3 and 4 m at
azimuths within +-30 degrees. A voxel's class is the label most of its observing pixels carry.
Development seeds only (100-109 draw the objects' sizes and the pose jitter).
"""

from __future__ import annotations

import argparse
import dataclasses
from types import SimpleNamespace

import numpy as np
import torch

WIDTH, HEIGHT = 64, 48
DOOR_Y, DOOR_WIDTH, POST = 2.0, 1.2, 0.06


def _builder_scene(builder, start_xy):
    from vista.labels import DEFAULT_LABELS

    vertices, faces, face_labels, face_materials, materials, _ = builder.build()
    vertices = torch.as_tensor(vertices)
    return SimpleNamespace(vertices=vertices, faces=torch.as_tensor(faces), face_labels=torch.as_tensor(face_labels),
                           face_materials=torch.as_tensor(face_materials), materials=materials,
                           labels=DEFAULT_LABELS, bounds=(vertices.min(0).values, vertices.max(0).values),
                           start_state=torch.tensor([start_xy[0], start_xy[1], 0.0]))


def _room(builder, lower, upper, height=2.6):
    from vista.labels import CEILING, FLOOR
    from vista.sim.shapes import Material, box

    (x0, y0), (x1, y1) = lower, upper
    floor = Material("checker", (0.75, 0.72, 0.65), (0.45, 0.42, 0.38), scale=0.5)
    ceiling = Material("noise", (0.95, 0.95, 0.93), (0.8, 0.8, 0.78), scale=0.4)
    size = (x1 - x0 + 0.2, y1 - y0 + 0.2, 0.05)
    builder.add(box(size), FLOOR, floor, translation=(0.5 * (x0 + x1), 0.5 * (y0 + y1), -0.025))
    builder.add(box(size), CEILING, ceiling, translation=(0.5 * (x0 + x1), 0.5 * (y0 + y1), height + 0.025))


def _wall(builder, x0, y0, x1, y1, z0=0.0, z1=2.6, label=None, thickness=0.1, material=None):
    """An axis-aligned box from (x0, y0) to (x1, y1) (one of them thickened by `thickness`)."""
    from vista.labels import WALL
    from vista.sim.shapes import Material, box

    material = material or Material("noise", (0.8, 0.75, 0.7), (0.5, 0.47, 0.44), scale=0.25)
    sx, sy = max(x1 - x0, thickness), max(y1 - y0, thickness)
    builder.add(box((sx, sy, z1 - z0)), WALL if label is None else label, material,
                translation=(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1)))


def _object(builder, name, xy, yaw, rng):
    from vista.labels import DEFAULT_LABELS
    from vista.sim.objects import OBJECTS
    from vista.sim.shapes import rotation_z

    parts = OBJECTS[name](rng)
    local = np.concatenate([p[0] for p in parts])
    centre = 0.5 * (local.min(0) + local.max(0))
    rotation = rotation_z(yaw)
    offset = rotation @ centre
    for vertices, faces, material in parts:
        builder.add((vertices, faces), DEFAULT_LABELS.by_name(name).id, material, rotation=rotation,
                    translation=(xy[0] - offset[0], xy[1] - offset[1], 0.0))


def door_scene(seed: int, sofa_distance: float = 2.0):
    """Start room [0, 4] x [0, 4], a wall at x = 4 with a door at y = 2 (posts 0.06 m, 0.14 m deep),
    the far room [4, 8] x [0, 4] with a sofa `sofa_distance` behind the wall, facing the door."""
    from vista.labels import DOOR_FRAME
    from vista.sim.shapes import Material, MeshBuilder

    rng = np.random.default_rng(seed)
    builder = MeshBuilder()
    _room(builder, (0.0, 0.0), (8.0, 4.0))
    for x0, y0, x1, y1 in ((0, -0.05, 8, -0.05), (0, 4.05, 8, 4.05), (-0.05, 0, -0.05, 4), (8.05, 0, 8.05, 4)):
        _wall(builder, x0, y0, x1, y1)
    a, b = DOOR_Y - DOOR_WIDTH / 2, DOOR_Y + DOOR_WIDTH / 2
    _wall(builder, 4.0, 0.0, 4.0, a)
    _wall(builder, 4.0, b, 4.0, 4.0)
    _wall(builder, 4.0, a, 4.0, b, z0=2.1)
    frame = Material("noise", (0.45, 0.3, 0.18), (0.3, 0.2, 0.1), scale=0.05)
    for y0, y1 in ((a, a + POST), (b - POST, b)):
        _wall(builder, 4.0, y0, 4.0, y1, z1=2.1, label=DOOR_FRAME, thickness=0.14, material=frame)
    _wall(builder, 4.0, a, 4.0, b, z0=2.1 - POST, z1=2.1, label=DOOR_FRAME, thickness=0.14, material=frame)
    _object(builder, "sofa", (4.0 + sofa_distance + 0.45, DOOR_Y + rng.uniform(-0.3, 0.3)), np.pi, rng)
    _object(builder, "table", (6.5, 0.7), 0.0, rng)
    return _builder_scene(builder, (2.0, 2.0))


def ladder_scene(seed: int):
    """A room [0, 6] x [0, 4] with an A-frame ladder at (0.6, 2) in front of the wall x = 0 (the
    rails' plane facing +x)."""
    from vista.sim.shapes import MeshBuilder

    rng = np.random.default_rng(seed)
    builder = MeshBuilder()
    _room(builder, (0.0, 0.0), (6.0, 4.0))
    for x0, y0, x1, y1 in ((0, -0.05, 6, -0.05), (0, 4.05, 6, 4.05), (-0.05, 0, -0.05, 4), (6.05, 0, 6.05, 4)):
        _wall(builder, x0, y0, x1, y1)
    _object(builder, "ladder", (0.6, 2.0), 0.0, rng)
    return _builder_scene(builder, (3.0, 2.0))


def door_states(seed: int) -> np.ndarray:
    """[N, 3] robot states in the start room looking through the door: an initialisation turn at
    three starts (the set points facing the door) and a few approaches, yaw jittered."""
    rng = np.random.default_rng([seed, 1])
    states = []
    for x, y in ((1.5, 1.2), (2.0, 2.8), (2.5, 1.9)):  # turns: 0.5 rad set points, those facing the door
        for yaw in np.arange(0.0, 2 * np.pi, 0.5) + rng.uniform(0, 0.5):
            states.append((x, y, yaw))
    for _ in range(12):  # approaches
        x, y = rng.uniform(1.0, 3.2), rng.uniform(0.8, 3.2)
        yaw = np.arctan2(DOOR_Y - y, 4.0 - x) + rng.uniform(-0.3, 0.3)
        states.append((x, y, yaw))
    return np.asarray(states)


def ladder_states(seed: int, distance: float, count: int = 6) -> np.ndarray:
    """[count, 3] states `distance` m from the ladder at azimuths within +-30 degrees, looking at it."""
    rng = np.random.default_rng([seed, 2, int(distance * 10)])
    azimuth = rng.uniform(-np.pi / 6, np.pi / 6, count)
    x = 0.6 + distance * np.cos(azimuth)
    y = 2.0 + distance * np.sin(azimuth)
    yaw = np.arctan2(2.0 - y, 0.6 - x) + rng.uniform(-0.15, 0.15, count)
    return np.stack([x, y, yaw], 1)


def render(scene, states):
    from vista.cameras import Cameras
    from vista.data.frame import PosedFrame
    from vista.geometry import intrinsics_from_fov
    from vista.sim.render import Renderer
    from vista.sim.robot import RobotModel

    K = intrinsics_from_fov(70.0, WIDTH, HEIGHT)
    c2w = RobotModel().camera_c2w(torch.as_tensor(states, dtype=torch.float32))
    views = Renderer(scene, device="cpu").render(Cameras(K, c2w, WIDTH, HEIGHT))
    return [PosedFrame(rgb=views.rgb[b], K=K, c2w=c2w[b], depth=views.depth[b], labels=views.labels[b],
                       timestamp=0.5 * b, name=f"f{b}") for b in range(len(states))]


def episode_config(overrides=()):
    """The explore CPU default's EpisodeConfig (configs/explore/explore.yaml) with the text cache."""
    from vista.study.explore import compose, episode_config as to_episode

    return to_episode(compose(["device=cpu", "log.rerun=false", "text_cache=vista/explore/minilm_texts.json",
                               *overrides]))


def observe(scene, frames, query, config=None, encoders=None):
    """The mapper fed `frames` (no training): its ObservedRelevance and the per-cell label counts
    (cells [C], label [C] majority label of the pixels observed there, -1: none)."""
    from vista.explore import episode_mapper
    from vista.semantic.field import distillation_targets_torch

    config = config or episode_config()
    mapper = episode_mapper(scene, config, query, target="sofa", device="cpu", seed=0, encoders=encoders)
    for frame in frames:
        mapper.add_frame(frame)
    observed = mapper.observations
    box = mapper.field_trainer.field
    cells, labels = [], []
    for frame in frames:
        pixels = torch.arange(frame.height * frame.width)
        features = torch.zeros(*mapper.image_encoder.grid_size(frame.height, frame.width), 1)
        points, _, weights = distillation_targets_torch(frame.depth, pixels, features, frame.K, frame.c2w,
                                                        box.lower, box.upper)
        flat, inside = observed._cells(points)
        keep = inside & (weights > 0)
        cells.append(flat[keep])
        labels.append(frame.labels.reshape(-1)[keep].long())
    cells, labels = torch.cat(cells), torch.cat(labels)
    count = torch.zeros(observed.sums.shape[0], 64, dtype=torch.float64)
    count.index_put_((cells, labels), torch.ones_like(cells, dtype=torch.float64), accumulate=True)
    majority = torch.where(count.sum(1) > 0, count.argmax(1), torch.full_like(cells[:1], -1).expand(count.shape[0]))
    return mapper, majority


def door_wall_voxels(observed, majority):
    """[C] bool: cells on the door's wall (x in [3.75, 4.25] m: jamb, lintel, wall beside the door)
    whose observing pixels are mostly structural (wall or door frame): 1.5-2.5 m from the sofa."""
    from vista.labels import DOOR_FRAME, WALL

    dims = observed.dims
    cell = torch.arange(int(np.prod(dims)))
    x = observed.lower[0] + (cell // (dims[1] * dims[2]) + 0.5).double() * observed.voxel_size
    return ((majority == WALL) | (majority == DOOR_FRAME)) & (x > 3.75) & (x < 4.25) & (observed.counts > 0)


def pooled(observed, cells) -> float:
    """Summed observed relevance over summed observations of `cells` (a detection's value)."""
    return float(observed.sums[cells].sum() / observed.counts[cells].sum()) if bool(cells.any()) else float("nan")


def turns(seed: int) -> dict[str, np.ndarray]:
    """door_states' three initialisation turns and all its poses together."""
    states = door_states(seed)
    n = (len(states) - 12) // 3
    return {"turn A": states[:n], "turn B": states[n:2 * n], "turn C": states[2 * n:3 * n], "all poses": states}


def measure(seeds, configs: dict) -> dict:
    """{config name: {row: [values]}} of the halo (sofa query, door wall), the sofa and the ladder."""
    from vista.labels import DEFAULT_LABELS

    sofa, ladder = DEFAULT_LABELS.by_name("sofa").id, DEFAULT_LABELS.by_name("ladder").id
    rows = {name: {} for name in configs}
    for seed in seeds:
        scene = door_scene(seed)
        for group, states in turns(seed).items():
            frames = render(scene, states)
            halo = None
            for name, config in configs.items():
                mapper, majority = observe(scene, frames, "find the sofa", config)
                observed = mapper.observations
                door = door_wall_voxels(observed, majority)
                mean = observed.sums / observed.counts.clamp(min=1e-12)
                if halo is None:  # the cells the first config (the old observation) scores >= 0.65:
                    halo = door & (mean >= 0.65)  # the field, trained on the same features, scores them alike
                out = rows[name]
                out.setdefault(f"halo pooled, {group}", []).append(pooled(observed, halo))
                out.setdefault(f"door wall voxel max, {group}", []).append(float(mean[door].max()))
                out.setdefault(f"sofa voxels, {group}", []).append(mean[(majority == sofa) & (observed.counts > 0)])
        scene = ladder_scene(seed)
        for distance in (1.0, 2.0, 3.0, 4.0):
            frames = render(scene, ladder_states(seed, distance))
            for name, config in configs.items():
                mapper, majority = observe(scene, frames, "find the ladder", config)
                observed = mapper.observations
                cells = (majority == ladder) & (observed.counts > 0)
                out = rows[name]
                out.setdefault(f"ladder pooled, {distance:.0f} m", []).append(pooled(observed, cells))
                out.setdefault(f"ladder voxels, {distance:.0f} m", []).append(
                    observed.sums[cells] / observed.counts[cells])
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument("--seeds", type=int, nargs="+", default=list(range(100, 105)))
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    configs = {"per pixel (old)": episode_config(["map.observed_depth_tolerance=null"]),
               "surface (default)": episode_config()}
    rows = measure(args.seeds, configs)
    print(f"seeds {args.seeds}; per seed: pooled values; voxels: p10 / median / max, share >= 0.8")
    for name, table in rows.items():
        print(f"== {name}")
        for row, items in table.items():
            if isinstance(items[0], float):
                values = np.asarray(items)
                print(f"  {row:28s} max {np.nanmax(values):.2f}, >= 0.8 in {int((values >= 0.8).sum())} of "
                      f"{len(values)}: {' '.join(f'{v:.2f}' for v in values)}")
            else:
                v = torch.cat(items).numpy()
                p = np.percentile(v, [10, 50, 100])
                print(f"  {row:28s} {p[0]:.2f} / {p[1]:.2f} / {p[2]:.2f}, {(v >= 0.8).mean() * 100:5.1f} % "
                      f"of {len(v)}")


if __name__ == "__main__":
    main()
