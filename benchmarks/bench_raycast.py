"""Simulator renderer: wp.Mesh ray casting of RGB + depth + labels for a batch of poses.

GPU run: `python -m benchmarks.bench_raycast --device cuda:0 --record` (the `hard` scene,
B = 1, 16, 64 views at 640x480 and a 256-view next-best-view pool at 160x120; plus the scene
generation and a 30-frame scripted capture). CPU: add --small (B = 1, 4 at 160x120).

One call of `Renderer.render` is timed (one kernel launch over B * H * W pixels, output
allocation included); rays / s = B * H * W / time.
"""

from __future__ import annotations

import time

from benchmarks.common import memo, parser, report, table, time_median
from vista import device as vista_device
from vista.cameras import Cameras
from vista.geometry import intrinsics_from_fov
from vista.sim import candidate_poses, capture_frames, make_scene


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    device = vista_device.resolve(args.device)
    began = time.perf_counter()
    scene = memo(args.memo, ("raycast-scene", "hard", 0), lambda: make_scene("hard", seed=0))
    generate_s = time.perf_counter() - began
    renderer = scene.renderer(device)
    sizes = [(1, 160, 120), (4, 160, 120)] if args.small else [(1, 640, 480), (16, 640, 480), (64, 640, 480),
                                                              (256, 160, 120)]
    repeats = 3 if args.small else args.repeats
    warmup = 1 if args.small else args.warmup
    rows = []
    for batch, width, height in sizes:
        K = intrinsics_from_fov(70.0, width, height)
        c2w = memo(args.memo, ("raycast-poses", batch), lambda: candidate_poses(scene, batch, seed=0)).to(device)
        cams = Cameras(K, c2w, width, height)
        seconds = time_median(lambda: renderer.render(cams), device, repeats, warmup)
        rays = batch * width * height
        rows.append([batch, f"{width}x{height}", rays, seconds * 1e3, rays / seconds / 1e6])
    frames = 30
    capture_s = None
    if args.memo is None:  # the capture plans its tour with CPU kernels: not replayable from the memo
        capture_s = time_median(lambda: capture_frames(scene, num_frames=frames, width=160, height=120, seed=0,
                                                       device=device), device, 1 if args.small else 3, 1)
    text = table(["views B", "image", "rays", "render ms", "Mrays / s"], rows)
    if args.memo is not None:
        setup = "scene and poses replayed from the --memo file (generation and the 30-frame capture not timed here)"
    else:
        setup = (f"generated in {generate_s:.2f} s (CPU); 30-frame 160x120 capture (poses + render + copy to "
                 f"PosedFrames) {capture_s:.3f} s")
    notes = f"Scene `hard` seed 0: {scene.faces.shape[0]} triangles, {setup}. Median of {repeats} after {warmup} warm-up."
    report("bench_raycast: simulator ray-cast renderer", device, text, args.record, notes=notes)


if __name__ == "__main__":
    main()
