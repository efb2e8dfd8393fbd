"""Selection time of every next-best-view method on one pool of candidates (issue 6, Sec. 5).

A simulated scene ("default" preset), a splat initialised from the depth of the training views
(the timing depends on the splat's size and the images, not on how well it is trained; its
opacity is set to a trained surface's 0.9, since the initial 0.1 lies below VISTA's min_opacity
and would leave VISTA's map empty), and a pool of candidate cameras. Each method's full `select(state, candidates, k)` is timed: VISTA
builds its VoxelMap from the splat's means and training cameras and renders gain for every
candidate; FisherRF accumulates the Fisher diagonal over the training views and every candidate
and selects greedily; Bayes' Rays accumulates its Hessian over the training views and renders
the uncertainty of every candidate; "vista-batch" is VISTA's batch-aware option (k scoring launches,
each pick counted as seen before the next). The paper claims VISTA costs "about the same or lower" than
the best competitor; the table reports each method and the ratio to VISTA.

    python -m benchmarks.bench_selection --device cuda:0 --record     # GPU: 100 + 100 cameras, 200x200
    python -m benchmarks.bench_selection --small --record             # CPU sizes
"""

from __future__ import annotations

from benchmarks.common import memo, parser, report, table, time_median
from vista import device as vista_device
from vista.cameras import Cameras
from vista.geometry import intrinsics_from_fov
from vista.score.base import ScoringState
from vista.score.bayesrays import BayesRaysScorer
from vista.score.fisherrf import FisherRFScorer
from vista.score.simple import RandomScorer, UniformScorer
from vista.score.vista_gain import VistaScorer
from vista.sim.capture import candidate_poses, render_frames
from vista.sim.scene import make_scene
from vista.splat.model import GaussianModel

# Trained surface Gaussians are nearly opaque; VistaScorer keeps those above min_opacity (0.3).
SURFACE_OPACITY = 0.9
# GPU sizes follow the VISTA authors' own check (100^3 grid, 200x200 pinhole with f = 100, 100
# training and 100 candidate cameras) with a 100k-Gaussian splat.
GPU = dict(width=200, height=200, fov=90.0, train=100, candidates=100, k=4, points=100_000, stride=2, resolution=100, lod=7)
CPU = dict(width=48, height=36, fov=70.0, train=3, candidates=8, k=2, points=1500, stride=2, resolution=32, lod=4)


def setup(size: dict, device: str, seed: int = 0, memo_path: str | None = None):
    def scene_and_poses():
        scene = make_scene("default", seed=seed)
        return scene, candidate_poses(scene, size["train"] + size["candidates"], seed=seed)

    scene, c2w = memo(memo_path, ("selection", seed, tuple(sorted(size.items()))), scene_and_poses)
    K = intrinsics_from_fov(size["fov"], size["width"], size["height"])
    frames = render_frames(scene, Cameras(K, c2w[: size["train"]], size["width"], size["height"]), device=device)
    model = GaussianModel.from_depth(frames, stride=size["stride"], max_points=size["points"], seed=seed, sh_degree=3,
                                     opacity=SURFACE_OPACITY, device=device)
    train = Cameras(K.to(device), c2w[: size["train"]].to(device), size["width"], size["height"])
    candidates = Cameras(K.to(device), c2w[size["train"]:].to(device), size["width"], size["height"])
    return model, frames, train, candidates


def main() -> None:
    args = parser(__doc__.splitlines()[0]).parse_args()
    device = vista_device.resolve(args.device)
    size = CPU if args.small else GPU
    model, frames, train, candidates = setup(size, device, memo_path=args.memo)
    occupied = VistaScorer(resolution=size["resolution"], device=device).voxel_map(ScoringState(model, train, frames)).occupied_indices()
    if occupied.numel() == 0:
        raise RuntimeError("bench_selection: VISTA's map of the benchmark splat has no occupied voxel; its time would be an empty map's")
    scorers = {
        "vista": lambda: VistaScorer(resolution=size["resolution"], device=device),
        "vista-batch": lambda: VistaScorer(resolution=size["resolution"], batch_aware=True, device=device),
        "fisherrf": FisherRFScorer,
        "bayesrays": lambda: BayesRaysScorer(lod=size["lod"]),
        "random": lambda: RandomScorer(0),
        "uniform": UniformScorer,
    }
    repeats = max(1, args.repeats if not args.small else min(args.repeats, 3))
    seconds = {}
    for name, make in scorers.items():
        scorer = make()

        def select(scorer=scorer):
            # A fresh state per call: VISTA's cached map would otherwise make repeats free.
            state = ScoringState(model, train, frames)
            return scorer.select(state, candidates, size["k"])

        seconds[name] = time_median(select, device, repeats=repeats, warmup=1 if args.small else args.warmup)
    rows = [
        [name, len(model), size["train"], len(candidates), f"{size['width']}x{size['height']}", size["k"], t, 1e3 * t / len(candidates), t / seconds["vista"]]
        for name, t in seconds.items()
    ]
    headers = ["method", "Gaussians", "train views", "candidates", "image", "k", "select s", "ms / candidate", "x VISTA"]
    verdict = "VISTA is cheaper than FisherRF" if seconds["vista"] < seconds["fisherrf"] else "VISTA is NOT cheaper than FisherRF"
    notes = (
        f"Full select() per method on one pool (VoxelMap resolution {size['resolution']}, {occupied.numel()} occupied voxels; "
        f"Bayes' Rays lod {size['lod']}; splat opacity {SURFACE_OPACITY}); "
        f"{verdict} on this device ({seconds['vista']:.4g} s vs {seconds['fisherrf']:.4g} s)."
    )
    report("bench_selection: next-best-view selection time", device, table(headers, rows), args.record, notes)


if __name__ == "__main__":
    main()
