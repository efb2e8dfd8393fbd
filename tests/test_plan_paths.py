"""shortest_paths against closed forms and a maze; tree reads; exact segment checks; horizons."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.plan_helpers import F, O, U, maze, supersampled_clear, top_from_classes
from vista.plan import horizon_waypoints, segments_clear, shortest_paths
from vista.plan.types import FREE, OCCUPIED, UNOBSERVED


def test_open_room_distances_are_octile():
    classes = np.full((30, 22), F, dtype=np.int8)
    top = top_from_classes(classes, radius=0.01)
    start = np.array([0.83, 1.27])  # cell (8, 12)
    paths = shortest_paths(top, start)
    i, j = np.meshgrid(np.arange(30), np.arange(22), indexing="ij")
    dx, dy = np.abs(i - 8), np.abs(j - 12)
    octile = 0.1 * (np.maximum(dx, dy) + (math.sqrt(2) - 1) * np.minimum(dx, dy))
    mask = top.traversable
    assert mask.sum() == (30 - 0) * 22  # radius below half a cell: the border is not inflated
    np.testing.assert_allclose(paths.distance[mask], octile[mask], rtol=1e-12, atol=1e-12)
    assert not paths.escaped
    np.testing.assert_array_equal(paths.source, [8, 12])


def test_maze_path_is_the_corridor():
    classes = maze()
    top = top_from_classes(classes)
    start = top.centres_of(np.array([1, 5]))  # top-left corridor end
    goal = np.array([7, 1])  # bottom-right end
    paths = shortest_paths(top, start)
    cells = paths.path_cells(goal)
    expected = [(x, 5) for x in range(1, 8)] + [(7, 4), (7, 3)] + [(x, 3) for x in range(6, 0, -1)] + [(1, 2)] \
        + [(x, 1) for x in range(1, 8)]
    assert [tuple(c) for c in cells] == expected
    # A one-cell corridor: its walls forbid cutting the corners, so every step is straight (0.1 m).
    assert paths.distance[7, 1] == pytest.approx(0.1 * (len(expected) - 1))
    assert paths.depth(goal[None])[0] == len(expected) - 1
    np.testing.assert_allclose(paths.path_xy(goal)[1:], top.centres_of(np.array(expected)))
    assert not np.isfinite(paths.distance[0, 0])  # a wall cell
    with pytest.raises(ValueError, match="cannot be reached"):
        paths.path_cells([0, 0])


def test_no_corner_cutting_between_diagonal_obstacles():
    classes = np.full((5, 5), F, dtype=np.int8)
    classes[2, 1] = O
    classes[1, 2] = O
    top = top_from_classes(classes)
    paths = shortest_paths(top, top.centres_of(np.array([1, 1])))
    # (1, 1) -> (2, 2) squeezes between two blocked cells: not allowed; the detour goes round.
    assert paths.distance[2, 2] > 0.1 * math.sqrt(2) + 1e-9
    # Open diagonal elsewhere: (1, 1) -> (0, 0) is one diagonal step.
    assert paths.distance[0, 0] == pytest.approx(0.1 * math.sqrt(2))


def _walk_predecessors(paths, cell):
    """Reference: follow predecessors one cell at a time."""
    ny = paths.top.shape[1]
    node = cell[0] * ny + cell[1]
    chain = [node]
    while paths.predecessors[chain[-1]] >= 0:
        chain.append(int(paths.predecessors[chain[-1]]))
    return np.array([[n // ny, n % ny] for n in chain[::-1]])


def test_tree_reads_match_a_predecessor_walk():
    rng = np.random.default_rng(1)
    classes = rng.choice([F, O], size=(25, 19), p=[0.8, 0.2]).astype(np.int8)
    classes[3, 4] = F
    top = top_from_classes(classes)
    paths = shortest_paths(top, top.centres_of(np.array([3, 4])))
    reachable = np.argwhere(paths.reachable)
    picks = reachable[rng.choice(len(reachable), 12, replace=False)]
    for cell in picks:
        reference = _walk_predecessors(paths, cell)
        np.testing.assert_array_equal(paths.path_cells(cell), reference)
        assert paths.depth(cell[None])[0] == len(reference) - 1
    # points_at: the point at arc s along the polyline of centres.
    arcs = rng.uniform(0.0, 1.2, (12, 5))
    points = paths.points_at(picks, arcs)
    for n, cell in enumerate(picks):
        poly = top.centres_of(_walk_predecessors(paths, cell))
        seg = np.linalg.norm(np.diff(poly, axis=0), axis=1)
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        for q in range(5):
            s = min(arcs[n, q], cum[-1])
            expected = np.array([np.interp(s, cum, poly[:, 0]), np.interp(s, cum, poly[:, 1])])
            np.testing.assert_allclose(points[n, q], expected, atol=1e-9)
    # snap: the nearest reachable cell.
    xy = rng.uniform(-0.5, 3.0, (20, 2))
    snapped = paths.snap(xy)
    assert paths.reachable[snapped[:, 0], snapped[:, 1]].all()
    cells, _ = top.to_cell(xy)
    d_best = np.linalg.norm(reachable[None] - cells[:, None], axis=-1).min(1)
    np.testing.assert_allclose(np.linalg.norm(snapped - cells, axis=1), d_best)


def test_segments_clear_is_exact_against_supersampling():
    rng = np.random.default_rng(2)
    mask = rng.random((20, 15)) > 0.15
    lower = np.array([-0.3, 0.2])
    a = lower + rng.uniform(-0.1, 2.1, (3000, 2)) * np.array([1.0, 0.75])
    b = a + rng.normal(0, 0.25, (3000, 2))
    exact = segments_clear(mask, lower, 0.1, a, b)
    brute = supersampled_clear(mask, lower, 0.1, a, b)
    assert 0.1 < exact.mean() < 0.9
    np.testing.assert_array_equal(exact, brute)
    # Axis-parallel and degenerate segments.
    c = lower + np.array([[0.05, 0.05], [0.55, 0.35], [1.05, 1.05]])
    np.testing.assert_array_equal(segments_clear(mask, lower, 0.1, c, c), supersampled_clear(mask, lower, 0.1, c, c))
    d = c + np.array([0.7, 0.0])
    np.testing.assert_array_equal(segments_clear(mask, lower, 0.1, c, d), supersampled_clear(mask, lower, 0.1, c, d))


def test_horizon_waypoints_stay_clear_and_evenly_spaced():
    classes = maze()
    big = np.kron(classes, np.ones((3, 3), dtype=np.int8))  # 27 x 21, corridors 3 cells wide
    top = top_from_classes(big, radius=0.06)  # inflation leaves the corridor's middle line
    start = top.centres_of(np.array([4, 16]))
    paths = shortest_paths(top, start)
    goals = np.argwhere(paths.reachable)[::7]
    xy, pulled = horizon_waypoints(paths, goals, count=8, spacing=0.35)
    a = np.concatenate([np.broadcast_to(start, (len(goals), 1, 2)), xy[:, :-1]], axis=1).reshape(-1, 2)
    b = xy.reshape(-1, 2)
    assert supersampled_clear(top.traversable, top.lower, top.cell_size, a, b).all()
    # Without a pull-back the waypoints are `spacing` apart along the path (or at the goal).
    lengths = paths.distance[goals[:, 0], goals[:, 1]]
    first = paths.points_at(goals, np.minimum(0.35, lengths)[:, None])[:, 0]
    moved = np.linalg.norm(xy[:, 0] - first, axis=1) > 1e-9
    assert moved.sum() <= pulled
    assert pulled > 0  # the maze's corners force pull-backs
    far = lengths > 8 * 0.35 + 1e-9
    assert far.any()


def _stepwise_horizon(paths, goals, count, spacing):
    """The reference of horizon_waypoints: its recursion written waypoint by waypoint."""
    top = paths.top
    n = len(goals)
    length = paths.distance[goals[:, 0], goals[:, 1]]
    steps = max(2, int(math.ceil(2.0 * spacing / top.cell_size)) + 1)
    fractions = np.arange(steps, 0, -1) / steps
    previous_xy, previous_arc = np.broadcast_to(paths.start_xy, (n, 2)).copy(), np.zeros(n)
    out, pulled = np.zeros((n, count, 2)), 0
    for k in range(count):
        mask = paths.first_segment_mask if k == 0 else paths.mask
        arc = np.minimum(previous_arc + spacing, length)
        point = paths.points_at(goals, arc[:, None])[:, 0]
        bad = np.flatnonzero(~segments_clear(mask, top.lower, top.cell_size, previous_xy, point))
        if len(bad):
            arcs = np.minimum(previous_arc[bad, None] + spacing * fractions[None, 1:], length[bad, None])
            points = paths.points_at(goals[bad], arcs)
            ok = segments_clear(mask, top.lower, top.cell_size,
                                np.broadcast_to(previous_xy[bad, None], points.shape).reshape(-1, 2),
                                points.reshape(-1, 2)).reshape(len(bad), steps - 1)
            found, first = ok.any(axis=1), np.argmax(ok, axis=1)
            arc[bad] = np.where(found, arcs[np.arange(len(bad)), first], previous_arc[bad])
            point[bad] = np.where(found[:, None], points[np.arange(len(bad)), first], previous_xy[bad])
            pulled += len(bad)
        out[:, k] = point
        previous_xy, previous_arc = point, arc
    return out, pulled


def test_horizon_waypoints_equal_the_stepwise_recursion():
    # Bit for bit, on a maze (many pull-backs), random clutter and an escaped start.
    rng = np.random.default_rng(4)
    big = np.kron(maze(), np.ones((3, 3), dtype=np.int8))
    clutter = np.where(rng.random((40, 30)) < 0.12, O, F).astype(np.int8)
    clutter[18:23, 13:18] = F
    wall = np.full((12, 10), F, dtype=np.int8)
    wall[6, 1:] = O
    cases = [(top_from_classes(big, radius=0.06), [4, 16]), (top_from_classes(clutter, radius=0.04), [20, 15]),
             (top_from_classes(wall, radius=0.12), [5, 3])]
    total_pulled, escaped = 0, []
    for top, cell in cases:
        start = top.centres_of(np.array(cell)) + rng.uniform(-0.03, 0.03, 2)
        paths = shortest_paths(top, start)
        escaped.append(paths.escaped)
        reachable = np.argwhere(paths.reachable)
        goals = reachable[rng.choice(len(reachable), size=min(300, len(reachable)), replace=False)]
        for count, spacing in ((8, 0.35), (5, 0.5), (8, 0.13), (3, 0.3), (1, 0.7)):
            xy, pulled = horizon_waypoints(paths, goals, count=count, spacing=spacing)
            ref_xy, ref_pulled = _stepwise_horizon(paths, goals, count, spacing)
            np.testing.assert_array_equal(xy, ref_xy)
            assert pulled == ref_pulled
            total_pulled += pulled
    assert escaped == [False, False, True]  # the first chords use the escape's mask
    assert total_pulled > 100  # the rounds after a pull-back ran
    xy, pulled = horizon_waypoints(paths, np.zeros((0, 2), dtype=np.int64), count=4, spacing=0.5)
    assert xy.shape == (0, 4, 2) and pulled == 0


def test_start_errors_and_escape():
    classes = np.full((12, 10), F, dtype=np.int8)
    classes[6, :] = O
    classes[9:, :] = U
    top = top_from_classes(classes, radius=0.12)
    with pytest.raises(ValueError, match="start_xy.*outside the map"):
        shortest_paths(top, [5.0, 0.5])
    with pytest.raises(ValueError, match="start_xy.*occupied"):
        shortest_paths(top, top.centres_of(np.array([6, 3])))
    with pytest.raises(ValueError, match="start_xy"):
        shortest_paths(top, [float("nan"), 0.5])
    # Next to the wall (inside its inflation): escapes to the nearest traversable cell.
    start = top.centres_of(np.array([5, 3]))
    paths = shortest_paths(top, start)
    assert paths.escaped
    assert top.traversable[paths.source[0], paths.source[1]]
    np.testing.assert_array_equal(paths.source, [4, 3])
    assert (paths.first_segment_mask == (top.classes != OCCUPIED)).all()
    # Boxed in: a free pocket between walls, narrower than the robot.
    pocket = np.full((7, 7), O, dtype=np.int8)
    pocket[3, 3] = F
    boxed = top_from_classes(pocket, radius=0.12)
    with pytest.raises(ValueError, match="no traversable cell"):
        shortest_paths(boxed, boxed.centres_of(np.array([3, 3])))
    # Boxed in with traversable cells elsewhere: none within 2 robot radii.
    far = np.full((12, 7), O, dtype=np.int8)
    far[1, 3] = F
    far[6:11, 1:6] = F
    boxed = top_from_classes(far, radius=0.12)
    assert boxed.traversable.any()
    with pytest.raises(ValueError, match="boxed in"):
        shortest_paths(boxed, boxed.centres_of(np.array([1, 3])))
    # No traversable cell anywhere: a map of unobserved space.
    blank = top_from_classes(np.full((6, 6), U, dtype=np.int8))
    with pytest.raises(ValueError, match="no traversable cell"):
        shortest_paths(blank, [0.3, 0.3])
    assert shortest_paths(blank, [0.3, 0.3], optimistic=True).reachable.all()
    assert FREE == 1 and UNOBSERVED == 0
