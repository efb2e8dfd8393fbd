"""The closed-loop episode and the study around it: end to end per method, determinism, resume,
the ground truth (success radius, wrong detections, SPL's shortest path), bad input."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from tests import explore_helpers as H
from vista.config import to_config
from vista.explore import Episode, EpisodeObserver, SearchTruth
from vista.study.explore import episode_config, read_episodes, run, validate_episode
from vista.explore.truth import footprint_distance
from vista.plan import DetectConfig, VistaPlanner, VistaPlannerConfig
from vista.plan.baselines import RandomPlanner

METHODS = ["vista", "rtguide", "semantic", "frontier", "random"]


@pytest.fixture(scope="module")
def encoders():
    from vista.semantic import encoders_from_config

    return encoders_from_config({"name": "label-text", "text": "minilm"}, labels=H.scene().labels, device="cpu")


@pytest.fixture(scope="module")
def tiny():
    return episode_config(H.tiny_config())


def test_every_method_runs_a_tiny_episode_and_writes_valid_results(tmp_path):
    cfg = H.tiny_config("log.rerun=true", "log.frames_every=8")
    records = run(cfg, tmp_path)
    saved = read_episodes(tmp_path / "results.json")  # schema-checked
    assert [r["episode"] for r in saved] == [r["method"] for r in records] == METHODS
    document = json.loads((tmp_path / "results.json").read_text())
    assert document["schema"] == "vista.explore/3" and document["complete"] and document["code"]["source"]
    for record in saved:
        name = record["method"]
        folder = tmp_path / name
        assert record["query"] == "find the ladder" and record["target"] == "ladder" and record["robot"] == "sim"
        assert record["end_time"] <= 5.0 + 1e-9 and record["frames"] >= 1 and record["train_steps"] > 0
        assert record["replans"] and all(r["map_seconds"] >= 0 for r in record["replans"])
        assert record["real_time_factor"] > 0
        assert (folder / "results.md").read_text().startswith("| method")
        assert (folder / "trajectory.png").stat().st_size > 1000
        assert (folder / "perception.png").stat().st_size > 1000
        assert (folder / "run.rrd").stat().st_size > 1000
        # The trajectory is recorded at every step and starts at the scene's start.
        traj = record["trajectory"]
        np.testing.assert_allclose([traj["x"][0], traj["y"][0]], H.scene().start_state[:2].numpy(), atol=1e-6)
        assert np.allclose(np.diff(traj["time"]), 0.1)
        # Path length is the sum of the recorded steps.
        xy = np.stack([traj["x"], traj["y"]], 1)
        assert record["path_length"] == pytest.approx(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum(), abs=1e-6)
    assert "| vista |" in (tmp_path / "results.md").read_text()
    assert (tmp_path / "trajectories.png").stat().st_size > 5000
    # Planned replans come after the initialisation turn (2 rad at 1 rad/s: 2 s).
    vista = saved[0]
    assert vista["init_time"] == pytest.approx(2.0)
    assert all(r["time"] >= 2.0 - 1e-6 for r in vista["replans"] if r["planned"])
    assert any(r["planned"] for r in vista["replans"])


def test_rerun_keeps_finished_episodes_and_reruns_changed_ones(tmp_path):
    cfg = H.tiny_config("method=[random,frontier]", "sim.budget=3.0")
    first = {r["episode"]: r for r in run(cfg, tmp_path)}
    again = {r["episode"]: r for r in run(cfg, tmp_path)}
    assert again == first  # kept as they were (wall times included): nothing reran
    changed = run(H.tiny_config("method=[random,frontier]", "sim.budget=3.0", "method.random.goal_tolerance=0.5"),
                  tmp_path)
    changed = {r["episode"]: r for r in changed}
    assert changed["random"]["params"]["goal_tolerance"] == 0.5
    assert changed["random"]["wall_seconds"] != first["random"]["wall_seconds"]  # it reran
    assert changed["frontier"] == first["frontier"]  # its parameters did not change: kept
    forced = {r["episode"]: r for r in run(H.tiny_config("method=[frontier]", "sim.budget=3.0", "resume.force=true"),
                                             tmp_path)}
    assert forced["frontier"]["wall_seconds"] != first["frontier"]["wall_seconds"]
    assert forced["frontier"]["trajectory"] == first["frontier"]["trajectory"]  # same seed, same run


def test_robot_over_mavlink_drives_an_episode():
    """robot=mavlink: the planner's waypoints go to the fake PX4 vehicle over MAVLink on loopback
    and its state comes back (wall clock)."""
    from vista.robot import make_robot

    cfg = H.tiny_config("robot=mavlink", "sim.budget=3.0", "robot.vehicle.max_speed=1.0", "robot.bridge.prestream=0.2")
    config = episode_config(cfg)
    scene = H.scene()
    with make_robot(cfg.robot, scene=scene) as robot:
        result = Episode(scene, "find the ladder", RandomPlanner(), config, seed=0, device="cpu", robot=robot).run()
        events = {e.kind for e in robot.events}
    record = result.to_dict()
    validate_episode(record)
    # Wall clock: a loaded machine renders fewer of the 2 Hz frames in 3 s (3 of 6 seen under load).
    assert record["robot"] == "wall" and record["end_time"] >= 3.0 - 0.2 and record["frames"] >= 2
    yaw = np.unwrap(record["trajectory"]["yaw"])
    assert yaw.max() - yaw.min() > 1.0  # the initialisation turn went through the vehicle
    assert "trajectory" in events


def _vista(seed: int = 0) -> VistaPlanner:
    return VistaPlanner(to_config(VistaPlannerConfig, {"seed": seed, "trajectories": {"count": 16, "waypoints": 4},
                                                      "score": {"width": 16, "height": 12}}))


def test_same_seed_same_trajectory(tiny, encoders):
    scene = H.scene()
    a = Episode(scene, "find the ladder", _vista(), tiny, seed=0, device="cpu", encoders=encoders).run()
    b = Episode(scene, "find the ladder", _vista(), tiny, seed=0, device="cpu", encoders=encoders).run()
    assert a.trajectory == b.trajectory
    assert [d["centroid"] for d in a.detections] == [d["centroid"] for d in b.detections]
    assert a.gaussians == b.gaussians and a.train_steps == b.train_steps
    # Another seed trains another splat: the map (and so the trajectory) differ.
    c = Episode(scene, "find the ladder", _vista(1), tiny, seed=1, device="cpu", encoders=encoders).run()
    assert c.gaussians != a.gaussians or c.trajectory != a.trajectory


def test_footprint_distance_against_sampled_rectangles():
    rng = np.random.default_rng(0)
    centres = np.array([[1.0, 2.0], [-3.0, 0.5]])
    yaws = np.array([0.3, -1.2])
    halves = np.array([[0.5, 0.2], [0.3, 0.8]])
    points = rng.uniform(-5, 4, (50, 2))
    u = np.linspace(-1, 1, 401)
    grid = np.stack(np.meshgrid(u, u), -1).reshape(-1, 2)
    expected = []
    for c, yaw, h in zip(centres, yaws, halves):  # brute force: distance to dense samples of the filled rectangle
        R = np.array([[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]])
        samples = (grid * h) @ R.T + c
        expected.append(np.linalg.norm(points[:, None] - samples[None], axis=-1).min(1))
    got = footprint_distance(points, centres, yaws, halves)
    np.testing.assert_allclose(got, np.stack(expected, 1), atol=3e-3)
    assert footprint_distance(centres[:1], centres, yaws, halves)[0, 0] == 0.0


def _brute_goal_distance(scene, name: str, radius: float) -> float:
    """l by brute force: the free, reachable cells within `radius` of a footprint (footprint_distance,
    checked above against sampled rectangles), nearest first by geodesic; the first whose segment to
    the footprint's nearest point (found on a dense sampling of the rectangle) is free of other
    obstacles at 1 cm steps."""
    grid = scene.occupancy()
    geodesic = grid.geodesic(scene.start_state[:2].numpy().astype(np.float64))
    centres = grid.cell_centres().reshape(-1, 2)
    objects = [o for o in scene.objects if o.name == name]
    near = footprint_distance(centres, [o.position[:2] for o in objects], [o.yaw for o in objects],
                              [o.half_extents[:2] for o in objects]).min(1) <= radius
    u = np.linspace(-1, 1, 101)
    square = np.stack(np.meshgrid(u, u), -1).reshape(-1, 2)
    outlines = []
    for o in objects:  # dense samples of every instance's rectangle, world frame
        c, si = math.cos(o.yaw), math.sin(o.yaw)
        outlines.append((square * np.asarray(o.half_extents[:2])) @ np.array([[c, si], [-si, c]]) + o.position[:2])
    flat = geodesic.reshape(-1)
    cells = np.flatnonzero(grid.free.reshape(-1) & np.isfinite(flat) & near)
    for cell in cells[np.argsort(flat[cells])]:  # brute force, nearest first
        p = centres[cell]
        gaps = [np.linalg.norm(o - p, axis=1) for o in outlines]
        k = int(np.argmin([g.min() for g in gaps]))
        end = outlines[k][int(np.argmin(gaps[k]))]
        steps = np.linspace(0, 1, max(2, int(np.linalg.norm(end - p) / 0.01) + 1))[:, None]
        points = p + steps * (end - p)
        own = np.array([np.linalg.norm(outlines[k] - q, axis=1).min() <= 0.03 for q in points])
        if np.all((scene.clearance(points) > 0) | own):
            return float(flat[cell])
    return math.inf


def test_truth_shortest_path_is_the_occupancy_geodesic_to_the_goal_region():
    scene = H.scene()
    truth = SearchTruth.of(scene, "ladder", 1.0)
    assert truth.shortest_path == pytest.approx(_brute_goal_distance(scene, "ladder", 1.0))
    ladder = scene.target_object
    assert truth.count == 1 and truth.room_of_target is not None
    assert truth.in_target_room(np.asarray(ladder.position[:2])[None])[0]
    # A class the scene does not hold: no goal, only failures possible.
    none = SearchTruth.of(scene, _absent_class(scene), 1.0)
    assert none.count == 0 and none.shortest_path is None and np.isinf(none.distance([[0.0, 0.0]])[0])
    # A larger radius can only shorten the path.
    assert SearchTruth.of(scene, "ladder", 2.0).shortest_path <= truth.shortest_path


def _absent_class(scene) -> str:
    from vista.sim.objects import OBJECTS

    present = {o.name for o in scene.objects}
    return next(name for name in OBJECTS if name not in present)


def test_goal_region_does_not_reach_through_walls():
    """A target hidden in the other room: cells within 1 m of it behind the wall are not in the
    goal region, so l is longer than the straight-line region would make it."""
    scene = H.scene("hard", 2, "ladder", "medium")  # seed 2: the ladder stands just behind the wall
    truth = SearchTruth.of(scene, "ladder", 1.0)
    assert truth.shortest_path == pytest.approx(_brute_goal_distance(scene, "ladder", 1.0))
    grid = scene.occupancy()
    geodesic = grid.geodesic(scene.start_state[:2].numpy().astype(np.float64))
    ladder = scene.target_object
    near = footprint_distance(grid.cell_centres().reshape(-1, 2), [ladder.position[:2]], [ladder.yaw],
                              [ladder.half_extents[:2]]).reshape(grid.shape) <= 1.0
    straight = float(geodesic[near & grid.free & np.isfinite(geodesic)].min())
    assert truth.shortest_path > straight + 0.5  # around the wall against through it


def test_success_radius_and_wrong_detection(tiny, encoders):
    """Detections of a map built from exact depth: the ladder's cluster lies within the success
    radius of the ladder (correct), a chair's cluster does not (a wrong detection)."""
    scene = H.scene()
    states = np.concatenate([H.turn_states(scene, 12), H.room_states(scene, 8)])
    config = dataclasses.replace(tiny, detect=DetectConfig(threshold=0.5, confirm_relevance=0.9, min_voxels=4,
                                                           min_view_bins=1))
    episode = Episode(scene, "find the ladder", RandomPlanner(), config, seed=0, device="cpu", encoders=encoders)
    from vista.online import MapUpdate

    ladder = scene.target_object
    def gap(o):
        ref = ([ladder.position[:2]], [ladder.yaw], [ladder.half_extents[:2]])
        return footprint_distance([o.position[:2]], *ref)[0, 0]

    names = {o.name for o in scene.objects} - {"ladder"}
    far_classes = sorted(n for n in names if min(gap(o) for o in scene.objects if o.name == n) > 2.0)
    checked = 0
    for label in ["ladder", *far_classes]:
        correct = label == "ladder"
        vmap = H.truth_map(scene, states, relevant_label=scene.labels.by_name(label).id)
        records, chosen = episode._detections(MapUpdate(0, None, vmap), 1.0)
        if chosen is None:
            assert not correct, "the ladder is in view from the start: it must be detected"
            continue  # an object the start views do not show
        checked += 1
        assert chosen["confirmed"] and chosen["correct"] is correct
        objects = [o for o in scene.objects if o.name == label]
        own = footprint_distance(np.asarray(chosen["centroid"][:2])[None], [o.position[:2] for o in objects],
                                 [o.yaw for o in objects], [o.half_extents[:2] for o in objects]).min()
        assert own < 0.5  # the cluster is that object's
        assert (chosen["distance"] <= 1.0) is correct
    assert checked >= 2  # the ladder and at least one object far from it
    # A smaller radius turns the same ladder detection into a wrong one when its centroid is farther.
    vmap = H.truth_map(scene, states, relevant_label=scene.labels.by_name("ladder").id)
    records, chosen = episode._detections(MapUpdate(0, None, vmap), 1.0)
    if chosen["distance"] > 0:
        strict = dataclasses.replace(config, success=dataclasses.replace(config.success, radius=chosen["distance"] / 2))
        strict_episode = Episode(scene, "find the ladder", RandomPlanner(), strict, seed=0, device="cpu",
                                 encoders=encoders)
        assert strict_episode._detections(MapUpdate(0, None, vmap), 1.0)[1]["correct"] is False


def test_query_without_instance_ends_without_success_and_says_so(tiny, encoders):
    scene = H.scene()
    absent = _absent_class(scene)
    result = Episode(scene, f"find the {absent}", RandomPlanner(), tiny, seed=0, target=absent, device="cpu",
                     encoders=encoders).run()
    record = result.to_dict()
    validate_episode(record)
    assert record["target_instances"] == 0 and record["shortest_path"] is None
    assert not record["success"] and record["spl"] == 0.0
    assert record["failure"] == "timeout"  # ran out of time, no false detection
    assert not any(d["confirmed"] for d in record["detections"])
    assert any(f"no instance of {absent!r}" in note for note in record["notes"])


def test_budget_rule_is_the_turn_plus_k_shortest_path_times(tiny, encoders):
    """budget = init turn + k l / v_max (closed form), every method alike; an episode that never
    confirms ends exactly there, and an unreachable goal falls back to sim.budget."""
    from vista.explore.episode import episode_budget, init_duration
    from vista.sim import robot_for

    scene = H.scene()
    model = robot_for(scene)
    truth = SearchTruth.of(scene, "ladder", tiny.success.radius)
    ruled = dataclasses.replace(tiny, sim=dataclasses.replace(tiny.sim, budget=60.0, budget_factor=1.5),
                                detect=dataclasses.replace(tiny.detect, confirm_relevance=1.5))
    turn = math.ceil(ruled.init.turn / (model.max_yaw_rate * ruled.init.chunk) - 1e-9) * ruled.init.chunk
    expected = turn + 1.5 * truth.shortest_path / model.max_speed
    assert init_duration(ruled, model) == pytest.approx(turn)
    assert episode_budget(ruled, truth.shortest_path, model) == pytest.approx(expected)
    assert episode_budget(ruled, None, model) == 60.0 and episode_budget(tiny, truth.shortest_path, model) == 5.0
    record = Episode(scene, "find the ladder", RandomPlanner(), ruled, seed=0, device="cpu", encoders=encoders).run()
    record = record.to_dict()
    validate_episode(record)
    assert record["budget"] == pytest.approx(expected) and record["failure"] == "timeout"
    assert record["end_time"] == pytest.approx(expected, abs=0.1 + 1e-9)
    for factor in (0.0, -1.0, float("inf"), True):
        with pytest.raises(ValueError, match="budget_factor"):
            episode_config({"sim": {"budget_factor": factor}})


def test_bad_input(tiny, encoders):
    scene = H.scene()
    with pytest.raises(ValueError, match="budget"):
        episode_config({"sim": {"budget": 0.0}})
    with pytest.raises(ValueError, match="budget"):
        episode_config({"sim": {"budget": -5.0}})
    with pytest.raises(ValueError, match="sim: unknown key"):
        episode_config({"sim": {"budjet": 5.0}})
    with pytest.raises(ValueError, match="iterations_per_frame"):
        episode_config({"splat": {"streaming": {"iterations_per_frame": 20}}})
    with pytest.raises(ValueError, match="method"):
        Episode(scene, "find the ladder", object(), tiny)
    with pytest.raises(ValueError, match="query"):
        Episode(scene, "  ", RandomPlanner(), tiny)
    # Start in collision: a start state inside the ladder.
    inside = dataclasses.replace(scene, start_state=torch.tensor([*scene.target_object.position[:2], 0.0]))
    with pytest.raises(ValueError, match="start: state .* collides"):
        Episode(inside, "find the ladder", RandomPlanner(), tiny, device="cpu", encoders=encoders)
    # Unknown method or scene: clear errors before any work.
    from hydra.errors import HydraException

    with pytest.raises(HydraException, match="nope"):
        H.tiny_config("method=[nope]")
    with pytest.raises(ValueError, match="scene.name"):
        run(H.tiny_config("scene.name=nowhere"), "/nonexistent/never-written")
    with pytest.raises(ValueError, match="method"):
        run(H.tiny_config("method=[]"), "/nonexistent/never-written")
    with pytest.raises(ValueError, match="episode record: failure"):
        record = json.loads(json.dumps({"failure": "bored"}))
        validate_episode({**_valid_record(), **record})


def _valid_record() -> dict:
    return H.record()


def test_schema_ties_outcome_fields_together():
    validate_episode(_valid_record())
    with pytest.raises(ValueError, match="ttr"):
        validate_episode({**_valid_record(), "ttr": 3.0})  # a failure has no TTR
    with pytest.raises(ValueError):
        validate_episode({**_valid_record(), "success": True, "failure": None, "ttr": 2.0})  # success needs `found`
    with pytest.raises(ValueError, match="spl"):
        validate_episode({**_valid_record(), "spl": 1.5})
    with pytest.raises(ValueError, match="frames"):
        bad = _valid_record()
        del bad["frames"]
        validate_episode(bad)
    # Schema vista.explore/2: the trace is required, and a detection's failed rules match `confirmed`.
    untraced = _valid_record()
    del untraced["trace"]
    with pytest.raises(ValueError, match="trace"):
        validate_episode(untraced)
    validate_episode(untraced, "vista.explore/1")  # results written before the trace
    with pytest.raises(ValueError, match="detections/0"):
        validate_episode({**_valid_record(), "detections": [H.detection(failed=["voxels"])]})  # confirmed, failed
    with pytest.raises(ValueError, match="detections/0"):
        validate_episode({**_valid_record(), "detections": [H.detection(confirmed=False)]})  # no rule named
    with pytest.raises(ValueError, match="detections/0"):
        validate_episode({**_valid_record(), "detections": [H.detection(confirmed=False, failed=["band"])]})
    validate_episode({**_valid_record(), "detections": [H.detection(confirmed=False, failed=["view_sectors"])]})
    with pytest.raises(ValueError, match="schema"):
        validate_episode(_valid_record(), "vista.explore/0")


def test_detections_leave_the_floor_out(tiny, encoders):
    """A relevant floor (a blurred field can spread an object's features into it) forms detections
    only without the episode's height band (detect_band, vista.plan.detect_targets' z_range)."""
    from vista.online import MapUpdate
    from vista.plan import detect_targets
    from vista.sim import labels as L

    scene = H.scene()
    vmap = H.truth_map(scene, H.turn_states(scene, 12), relevant_label=L.FLOOR)
    everywhere = detect_targets(vmap, threshold=0.5)
    assert everywhere and max(d.voxel_count for d in everywhere) > 20
    assert all(d.centroid[2] < 0.1 for d in everywhere)
    episode = Episode(scene, "find the ladder", RandomPlanner(), tiny, seed=0, device="cpu", encoders=encoders)
    assert episode._detections(MapUpdate(0, None, vmap), 1.0) == ([], None)
    with pytest.raises(ValueError, match="z_range"):
        detect_targets(vmap, threshold=0.5, z_range=(1.0, 0.5))


class _Capture(EpisodeObserver):
    """An Episode observer keeping what the trace is checked against: every frame's label image, and
    at every replan the target's voxel statistics recomputed with numpy from the VoxelMap."""

    def __init__(self, scene, target: str, sectors: int):
        self.ladder = next(o for o in scene.objects if o.name == target)
        self.sectors = sectors
        self.frames, self.stats = [], []

    def frame(self, episode, frame):
        self.frames.append((float(episode.state.t), frame.labels.numpy().copy()))

    def replanned(self, episode, update, plan, detections):
        from vista.map import directions as dirs

        vmap = update.voxel_map  # rebuilt in place at the next replan: read it now
        centres = vmap.voxel_centers().numpy().astype(np.float64)
        relevance = vmap.relevance.numpy()
        o = self.ladder
        c, s = math.cos(o.yaw), math.sin(o.yaw)
        offset = centres[:, :2] - np.asarray(o.position[:2])
        local = np.stack([c * offset[:, 0] + s * offset[:, 1], -s * offset[:, 0] + c * offset[:, 1]], 1)
        gap = np.linalg.norm(np.maximum(np.abs(local) - np.asarray(o.half_extents[:2]), 0.0), axis=1)
        on = (gap <= vmap.voxel_size) & (centres[:, 2] > 1.5 * vmap.voxel_size)
        bins = np.flatnonzero(vmap.direction_masks().numpy()[on].any(0))  # the bins any target voxel stored
        towards_camera = -dirs.bin_centers(dirs.bins_per_edge(vmap.max_directions))[bins]
        flat = np.linalg.norm(towards_camera[:, :2], axis=1) > 1e-3
        azimuth = np.arctan2(towards_camera[flat, 1], towards_camera[flat, 0])
        sectors = np.unique(np.floor((azimuth + np.pi) / (2 * np.pi) * self.sectors).astype(int) % self.sectors)
        self.stats.append({"time": float(episode.state.t), "target_voxels": int(on.sum()),
                           "target_relevance": float(relevance[on].mean()) if on.any() else None,
                           "target_max_relevance": float(relevance[on].max()) if on.any() else None,
                           "target_view_sectors": len(sectors)})


def test_perception_trace_of_a_tiny_episode(encoders):
    """The trace against brute force: the target's pixels recounted in every frame's label image,
    its voxel statistics recomputed from the VoxelMap at every replan, the events in pipeline
    order. Lax detection thresholds (the tiny field's relevance stays below 0.35) so that
    detections form in the 5 s."""
    from vista.explore.config import TraceConfig
    from vista.explore.trace import events
    from vista.plan import failed_rules

    config = episode_config(H.tiny_config("detect.threshold=0.25", "detect.confirm_relevance=0.28",
                                          "detect.min_view_bins=2"))
    assert config.trace.min_pixels == TraceConfig().min_pixels == 4  # explore.yaml and the dataclass agree
    scene = H.scene()
    capture = _Capture(scene, "ladder", config.detect.view_sectors)
    record = Episode(scene, "find the ladder", RandomPlanner(), config, seed=0, device="cpu", encoders=encoders,
                     observers=[capture]).run().to_dict()
    validate_episode(record)
    trace = record["trace"]
    ladder_id = scene.labels.by_name("ladder").id
    assert trace["label_ids"] == [ladder_id] and trace["min_pixels"] == 4
    # Pixels: a brute-force recount over the frames the mapper received.
    times = [t for t, _ in capture.frames]
    counts = [int((labels == ladder_id).sum()) for _, labels in capture.frames]
    assert len(times) == record["frames"] and trace["frames"] == {"time": times, "target_pixels": counts}
    first_pixels = next((t for t, n in zip(times, counts) if n >= 4), None)
    assert trace["events"]["first_pixels"] == first_pixels is not None  # the ladder is in view from the start
    assert 0 < max(counts) < 32 * 24
    # Per replan: the target's voxels, mean and max relevance, view sectors.
    assert len(capture.stats) == len(record["replans"]) >= 2
    for replan, expected in zip(record["replans"], capture.stats):
        assert replan["time"] == expected["time"] and replan["target_voxels"] == expected["target_voxels"]
        assert replan["target_view_sectors"] == expected["target_view_sectors"]
        for key in ("target_relevance", "target_max_relevance"):
            assert (replan[key] is None) == (expected[key] is None)
            if expected[key] is not None:
                assert replan[key] == pytest.approx(expected[key], rel=1e-6)
    assert any(s["target_voxels"] > 0 and s["target_view_sectors"] > 0 for s in capture.stats)
    # Every detection names the rules it failed, as the stopping rule decides.
    assert record["detections"]
    for d in record["detections"]:
        assert d["failed"] == list(failed_rules(d, config.detect)) and d["confirmed"] == (not d["failed"])
    # Events: from the independent recounts, in pipeline order.
    happened = trace["events"]
    assert happened == events(record)
    assert happened["first_voxels"] == next(s["time"] for s in capture.stats if s["target_voxels"] > 0)
    assert happened["first_detection"] == min(d["time"] for d in record["detections"] if d["correct"])
    if record["success"]:
        assert happened["confirmation"] == record["ttr"]
    order = [happened[name] for name in ("first_pixels", "first_voxels", "first_detection", "confirmation")]
    assert None not in order[:3]
    reached = [t for t in order if t is not None]
    assert reached == sorted(reached)


def test_rerun_never_keeps_episodes_of_the_earlier_schema(tmp_path):
    """A run directory of schema vista.explore/1 (no perception trace) with an episode of the same
    code, protocol and parameters: even resume.ignore_code=true reruns it under the current schema."""
    from vista.study.explore.study import protocol_key
    from vista.study.methods import method_configs, method_params
    from vista.study.provenance import code_version
    from vista.study.results import write_json

    cfg = H.tiny_config("method=[random]", "sim.budget=2.0", "resume.ignore_code=true")
    old = H.record(episode="random", method="random", params=method_params(method_configs(cfg.method)["random"]))
    del old["trace"]
    write_json(tmp_path / "results.json", {"schema": "vista.explore/1", "code": code_version(), "device": "cpu",
                                           "protocol": protocol_key(cfg, "cpu"), "complete": True, "trials": [old]})
    (record,) = run(cfg, tmp_path)
    assert record["trace"]["frames"]["time"] and record["wall_seconds"] != old["wall_seconds"]
    assert json.loads((tmp_path / "results.json").read_text())["schema"] == "vista.explore/3"
    assert read_episodes(tmp_path / "results.json") == [record]


def test_study_rule_confirms_one_well_observed_view_sector():
    """explore.yaml's stopping rule: one view sector suffices where the camera itself saw the query
    (docs/explore.md item 10); the observed test, not a second sector, keeps a halo out."""
    from vista.plan import Detection, confirmed, failed_rules
    from vista.study.explore import compose

    rule = compose(["log.rerun=false"]).detect
    one_sector = Detection(centroid=np.zeros(3), lower=np.zeros(3), upper=np.ones(3), voxel_count=rule.min_voxels,
                           mean_relevance=rule.confirm_relevance, max_relevance=0.95, view_bins=1,
                           voxels=np.zeros((rule.min_voxels, 3), dtype=np.int64),
                           observed_relevance=rule.confirm_observed, observations=6.0)
    assert confirmed(one_sector, rule)
    halo = Detection(**{**one_sector.__dict__, "observed_relevance": rule.confirm_observed - 0.1})
    assert failed_rules(halo, rule) == ("observed",)
    unseen = Detection(**{**one_sector.__dict__, "view_bins": 0})
    assert failed_rules(unseen, rule) == ("view_sectors",)


def test_study_vista_keeps_a_floor_under_the_geometric_weight():
    """explore.yaml's VISTA: c decays as the paper's beta^i down to method.vista.score.c_min and no
    further (docs/explore.md item 12); the library's planner keeps the paper's schedule."""
    from omegaconf import OmegaConf

    from vista.config import to_config
    from vista.plan import VistaPlannerConfig, geometric_weight
    from vista.study.explore import compose

    node = OmegaConf.to_container(compose(["log.rerun=false"]).method.vista, resolve=True)
    node.pop("_target_")
    study = to_config(VistaPlannerConfig, node, "method.vista").score
    paper = VistaPlannerConfig().score
    assert study.c_min == 0.5 and paper.c_min == 0.0
    late = 40  # 40 s of replans: 0.95^40 = 0.13
    assert geometric_weight(study.c, study.beta, late, study.c_min) == 0.5
    assert geometric_weight(paper.c, paper.beta, late, paper.c_min) == pytest.approx(paper.beta**late)
    early = 5
    assert geometric_weight(study.c, study.beta, early, study.c_min) == pytest.approx(study.beta**early)
