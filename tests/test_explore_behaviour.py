"""Behaviour at small size with fixed seeds: VISTA finds a visible target (easy map), and on the
hard map it reaches the room that hides the target (confirms it or enters), where the greedy
semantic baseline does not get first. These are single episodes (a sweep gives the statistics): they check that the closed
loop does what the paper's method is for, not how often."""

from __future__ import annotations

from vista.explore import Episode
from vista.study.methods import MethodContext, build_method
from vista.study.explore import compose, episode_config, make_scene_of

# The CPU default at a smaller camera and training budget (a few seconds per episode).
SMALL = ["log.rerun=false", "device=cpu", "camera.width=48", "camera.height=36", "sim.train_steps_per_second=8",
         "method.vista.trajectories.count=32", "sim.budget_factor=null"]


def _episode(method: str, overrides: list[str]):
    cfg = compose([*SMALL, *overrides])
    planner = build_method(method, cfg.method[method], MethodContext(method, int(cfg.seed), "cpu"))
    return Episode(make_scene_of(cfg), str(cfg.query.text), planner, episode_config(cfg),
                   seed=int(cfg.seed), target=str(cfg.query.target), device="cpu").run()


def test_vista_confirms_a_visible_target_on_the_easy_map():
    result = _episode("vista", ["scene=easy", "scene.layout.distance=close", "sim.budget=25"])
    assert result.success, (result.failure, result.end_time)
    assert result.found["correct"] and result.found["confirmed"]
    assert result.found["distance"] <= 1.0 and result.found["view_bins"] >= compose(SMALL).detect.min_view_bins
    assert result.ttr <= 25.0 and 0 < result.spl <= 1


def _reached(result):
    """When the robot first got at the target: it confirmed it (possibly through the door) or
    stood in the room that holds it, whichever came first; None if neither."""
    times = [t for t in (result.ttr if result.success else None, result.target_room_entry) if t is not None]
    return min(times) if times else None


def test_vista_reaches_the_hiding_room_before_the_semantic_baseline_on_the_hard_map():
    """Measured: the time each method's robot first confirms the (hidden) ladder or stands inside
    the room that holds it, over the same 14 s of simulated time from the same start."""
    hard = ["scene=hard", "scene.layout.distance=medium", "sim.budget=14"]
    vista = _episode("vista", hard)
    semantic = _episode("semantic", hard)
    assert vista.scene["visible_fraction"] == 0.0 and _reached(vista) is not None
    assert _reached(semantic) is None or _reached(semantic) > _reached(vista)
