"""Shortest paths on a TopDownMap and the path utilities every planner shares.

    paths = shortest_paths(top, start_xy)                 # one Dijkstra from the robot
    paths.distance, paths.reachable                       # [nx, ny] metres, bool
    goal = paths.snap(xy)                                 # nearest reachable cells [N, 2]
    cells = paths.path_cells(goal[0])                     # [K, 2] start cell first
    xy = paths.points_at(goal, arc)                       # points at arc lengths [N, Q] along paths
    xy = horizon_waypoints(paths, goal, count=8, spacing=0.5)   # [N, 8, 2], collision-free chords
    ok = segments_clear(mask, top.lower, top.cell_size, a, b)  # exact grid test of segments

Graph: 8-connected over the search mask (traversable cells), edge length = centre distance
(cell or cell * sqrt(2)); a diagonal step needs both cells it passes between in the mask (no
corner cutting). scipy.sparse.csgraph.dijkstra runs once per call from the start cell and
gives the distance field and the predecessor tree. Paths are read off the tree with binary
lifting (jump tables built once, vectorised over all queries): no Python loop over cells.

Search mask and the start (decisions):
- The mask is `top.traversable` (or `top.traversable_optimistic` with `optimistic=True`); what
  the robot cannot see around its own base is handled when flattening (vista.plan.topdown).
- The start outside the map, or in an occupied cell: ValueError naming start_xy. A map without
  a traversable cell: ValueError. A start cell outside the mask (the robot stands within its
  radius of an obstacle cell, e.g. after a discretisation change) escapes to the nearest mask
  cell within 2 robot radii whose straight segment from the robot crosses no occupied cell;
  `escaped` says so, and the first segment of every path may then cross inflated or unobserved
  cells (never occupied ones). No such cell: ValueError (boxed in).
- Arc lengths are measured from the start cell's centre along the path of cell centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage
from scipy.sparse.csgraph import dijkstra

from vista.map.voxel_map import OCCUPIED
from vista.plan.types import TopDownMap, _finite_array
from vista.sim.occupancy import grid_graph

__all__ = ["ShortestPaths", "grid_graph", "horizon_waypoints", "segments_clear", "shortest_paths"]

_SQRT2 = math.sqrt(2.0)


def segments_clear(mask: np.ndarray, lower, cell_size: float, a, b) -> np.ndarray:
    """[N] bool: every cell that the segment a -> b (a, b [N, 2] world points) passes through is
    in `mask` [nx, ny]; a segment that leaves the grid is not clear.

    Exact: the cells are those of both end points and of the midpoints between consecutive
    crossings of the segment with grid lines (a crossing through a lattice corner touches the
    two side cells at one point only, and they are not counted).
    """
    mask = np.asarray(mask, dtype=bool)
    a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 2)
    if len(a) == 0:
        return np.zeros(0, dtype=bool)
    ua = (a - np.asarray(lower)) / cell_size
    ub = (b - np.asarray(lower)) / cell_size
    d = ub - ua
    lo = np.floor(np.minimum(ua, ub))
    hi = np.floor(np.maximum(ua, ub))
    crossings = (hi - lo).astype(np.int64)  # [N, 2] grid lines crossed per axis
    parts = [np.zeros((len(a), 1)), np.ones((len(a), 1))]
    for axis in (0, 1):
        m = int(crossings[:, axis].max())
        if m == 0:
            continue
        lines = lo[:, axis:axis + 1] + 1 + np.arange(m)[None]  # [N, m]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (lines - ua[:, axis:axis + 1]) / d[:, axis:axis + 1]
        t = np.where(np.arange(m)[None] < crossings[:, axis:axis + 1], t, 1.0)
        parts.append(t)
    t = np.sort(np.concatenate(parts, axis=1), axis=1)  # [N, M]
    mid = 0.5 * (t[:, 1:] + t[:, :-1])
    used = (t[:, 1:] - t[:, :-1]) > 1e-12
    samples = np.concatenate([mid, np.zeros((len(a), 1)), np.ones((len(a), 1))], axis=1)
    used = np.concatenate([used, np.ones((len(a), 2), dtype=bool)], axis=1)
    points = ua[:, None, :] + samples[..., None] * d[:, None, :]  # [N, M + 1, 2] in cell units
    cells = np.floor(points).astype(np.int64)
    inside = np.all((cells >= 0) & (cells < np.asarray(mask.shape)), axis=-1)
    safe = np.clip(cells, 0, np.asarray(mask.shape) - 1)
    ok = inside & mask[safe[..., 0], safe[..., 1]]
    return np.all(ok | ~used, axis=1)


@dataclass
class ShortestPaths:
    """Distance field and predecessor tree of one Dijkstra from the robot.

    Attributes:
        top: the map searched.
        mask: [nx, ny] bool the cells the search could use.
        start_xy: [2] the robot's position.
        source: [2] int64 the start cell (the escape cell when `escaped`).
        distance: [nx, ny] float64 path length from the source cell's centre, metres (inf:
            unreachable).
        predecessors: [nx * ny] int64 previous cell (C-order id) on the shortest path, -1 at the
            source and at unreachable cells.
        escaped: the robot's own cell was not in the mask (see the module docstring).
        first_segment_mask: [nx, ny] bool the cells the first segment from the robot may cross
            (the mask, or every non-occupied cell after an escape).
    """

    top: TopDownMap
    mask: np.ndarray
    start_xy: np.ndarray
    source: np.ndarray
    distance: np.ndarray
    predecessors: np.ndarray
    escaped: bool
    first_segment_mask: np.ndarray
    _jumps: np.ndarray | None = field(default=None, repr=False)

    @property
    def reachable(self) -> np.ndarray:
        """[nx, ny] bool cells with a path from the robot."""
        return np.isfinite(self.distance)

    def _jump_tables(self) -> np.ndarray:
        """[L, nx * ny] int64: the 2^l-th ancestor of every cell (the source and unreachable
        cells are their own parents)."""
        if self._jumps is None:
            n = self.predecessors.shape[0]
            parent = np.where(self.predecessors >= 0, self.predecessors, np.arange(n))
            levels = max(1, int(math.ceil(math.log2(max(n, 2)))) + 1)
            tables = [parent]
            for _ in range(levels - 1):
                tables.append(tables[-1][tables[-1]])
            self._jumps = np.stack(tables)
        return self._jumps

    def _ids(self, cells) -> np.ndarray:
        cells = np.asarray(cells, dtype=np.int64)
        return cells[..., 0] * self.top.shape[1] + cells[..., 1]

    def _cells(self, ids) -> np.ndarray:
        ids = np.asarray(ids, dtype=np.int64)
        return np.stack([ids // self.top.shape[1], ids % self.top.shape[1]], axis=-1)

    def snap(self, xy) -> np.ndarray:
        """[N, 2] int64: the reachable cell nearest (Euclidean, between centres) to each point
        xy [N, 2]; points outside the grid are first moved to the nearest cell."""
        cells, _ = self.top.to_cell(np.asarray(xy, dtype=np.float64).reshape(-1, 2))
        reach = self.reachable
        nearest = ndimage.distance_transform_edt(~reach, return_distances=False, return_indices=True)
        return np.stack([nearest[0][cells[:, 0], cells[:, 1]], nearest[1][cells[:, 0], cells[:, 1]]], axis=-1)

    def depth(self, cells) -> np.ndarray:
        """[...] int64 number of steps from the source to each reachable cell [..., 2]."""
        jumps = self._jump_tables()
        x = self._ids(cells)
        steps = np.zeros_like(x)
        source = self._ids(self.source)
        for level in range(jumps.shape[0] - 1, -1, -1):
            # Jump while the 2^level-th ancestor is still below the source (its own parent).
            up = jumps[level][x]
            move = up != source
            x = np.where(move, up, x)
            steps = steps + np.where(move, 1 << level, 0)
        return steps + (x != source)

    def ancestors(self, cells, steps) -> np.ndarray:
        """[..., 2] the cells `steps` [...] steps up the tree from `cells` [..., 2]."""
        jumps = self._jump_tables()
        x = self._ids(cells)
        steps = np.asarray(steps, dtype=np.int64)
        for level in range(jumps.shape[0]):
            bit = (steps >> level) & 1
            x = np.where(bit == 1, jumps[level][x], x)
        return self._cells(x)

    def path_cells(self, cell) -> np.ndarray:
        """[K, 2] int64 cells of the shortest path from the source to `cell` [2] (both included);
        ValueError if it is unreachable."""
        cell = np.asarray(cell, dtype=np.int64).reshape(2)
        if not self.reachable[cell[0], cell[1]]:
            raise ValueError(f"cell: {cell.tolist()} cannot be reached from start {self.start_xy.tolist()}")
        k = int(self.depth(cell[None])[0])
        return self.ancestors(np.broadcast_to(cell, (k + 1, 2)), k - np.arange(k + 1))

    def path_xy(self, cell) -> np.ndarray:
        """[K + 1, 2] world path from the robot's position through the cell centres to `cell`."""
        return np.concatenate([self.start_xy[None], self.top.centres_of(self.path_cells(cell))])

    def locate(self, cells, arc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Where arc lengths arc [N, Q] (metres from the source cell's centre, clipped to
        [0, path length]) fall on the paths to cells [N, 2]: (ids of the cell at or before,
        ids of the next cell, fraction of the way between them), each [N, Q]; at the path's end
        both ids are the goal's. Two paths with equal (before, after) ids agree up to that arc."""
        jumps = self._jump_tables()
        target = self._ids(cells)  # [N]
        dist = self.distance.reshape(-1)
        length = dist[target]
        if not np.all(np.isfinite(length)):
            raise ValueError("cells: every cell must be reachable from the start")
        arc = np.clip(np.asarray(arc, dtype=np.float64), 0.0, length[:, None])
        x = np.broadcast_to(target[:, None], arc.shape).copy()
        beyond = dist[x] > arc
        # Shallowest ancestor still beyond the arc length: its parent is at or before it.
        for level in range(jumps.shape[0] - 1, -1, -1):
            up = jumps[level][x]
            x = np.where(beyond & (dist[up] > arc), up, x)
        parent = np.where(beyond, jumps[0][x], x)
        d0, d1 = dist[parent], dist[x]
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(d1 > d0, (arc - d0) / (d1 - d0), 0.0)
        return parent, x, w

    def points_at(self, cells, arc) -> np.ndarray:
        """[N, Q, 2] points at arc lengths arc [N, Q] (metres from the source cell's centre,
        clipped to [0, path length]) along the paths to cells [N, 2]."""
        parent, child, w = self.locate(cells, arc)
        p0 = self.top.centres_of(self._cells(parent))
        p1 = self.top.centres_of(self._cells(child))
        return p0 + w[..., None] * (p1 - p0)


def _disc(top: TopDownMap, xy: np.ndarray, radius: float) -> np.ndarray:
    centres = top.cell_centres()
    return np.linalg.norm(centres - xy, axis=-1) <= radius


def shortest_paths(top: TopDownMap, start_xy, *, optimistic: bool = False) -> ShortestPaths:
    """One Dijkstra from the robot over the traversable cells (see the module docstring).

    Args:
        top: the flattened map.
        start_xy: [2] robot position, metres.
        optimistic: search unobserved cells too (`top.traversable_optimistic`).
    """
    start = _finite_array(start_xy, "start_xy", (2,))
    cell, inside = top.to_cell(start)
    if not inside:
        raise ValueError(f"start_xy: {start.tolist()} lies outside the map [{top.lower.tolist()}, {top.upper.tolist()}]")
    if top.classes[cell[0], cell[1]] == OCCUPIED:
        raise ValueError(f"start_xy: {start.tolist()} is inside an occupied cell {cell.tolist()}")
    mask = top.mask(optimistic).copy()
    if not mask.any():
        raise ValueError("top: the map has no traversable cell (no observed-free cell clear of obstacles by the robot "
                         "radius); try optimistic=True")
    escaped = not bool(mask[cell[0], cell[1]])
    first_segment_mask = mask
    source = cell
    if escaped:
        not_occupied = top.classes != OCCUPIED
        near = mask & _disc(top, start, 2.0 * top.robot_radius)
        candidates = np.argwhere(near)
        if len(candidates):
            centres = top.centres_of(candidates)
            order = np.argsort(np.linalg.norm(centres - start, axis=1), kind="stable")
            candidates, centres = candidates[order], centres[order]
            clear = segments_clear(not_occupied, top.lower, top.cell_size, np.broadcast_to(start, centres.shape),
                                   centres)
            candidates = candidates[clear]
        if len(candidates) == 0:
            raise ValueError(f"start_xy: {start.tolist()} is boxed in: no traversable cell within 2 x robot radius "
                             f"({2.0 * top.robot_radius} m) reachable without crossing an occupied cell")
        source = candidates[0]
        first_segment_mask = not_occupied
    graph = grid_graph(mask, top.cell_size)
    source_id = int(source[0] * top.shape[1] + source[1])
    distance, predecessors = dijkstra(graph, directed=True, indices=source_id, return_predecessors=True)
    predecessors = np.where(predecessors < 0, -1, predecessors).astype(np.int64)
    return ShortestPaths(top=top, mask=mask, start_xy=start, source=np.asarray(source, dtype=np.int64),
                         distance=distance.reshape(top.shape), predecessors=predecessors, escaped=escaped,
                         first_segment_mask=first_segment_mask)


def horizon_waypoints(paths: ShortestPaths, goals, count: int, spacing: float) -> tuple[np.ndarray, int]:
    """`count` waypoints along the paths to goals [N, 2] (cells), `spacing` metres of arc apart,
    starting after the robot's position; a path shorter than the horizon ends at its goal and
    repeats it.

    Every chord between consecutive waypoints (the robot's position first) stays in the search
    mask: a chord that would cut a corner of the grid path through a blocked cell pulls its
    waypoint back along the path to the farthest point whose chord is clear (searched on a grid
    of arc positions finer than half a cell), and the next waypoint continues from there.

    The rule is a recursion along the horizon, waypoint by waypoint. It runs in rounds: each
    round places, for every path still open, all its remaining waypoints as if no chord cut a
    corner (one batched `points_at` and `segments_clear`), keeps them up to the first chord that
    does, and pulls that one back; a path is open for as many rounds as it has pull-backs, plus
    one. Every operation is elementwise per path and waypoint, so the result is bit for bit the
    waypoint-by-waypoint one (tests/test_plan_paths.py keeps that loop as the reference).

    Returns:
        (xy [N, count, 2], number of waypoints pulled back).
    """
    goals = np.asarray(goals, dtype=np.int64).reshape(-1, 2)
    n = goals.shape[0]
    top = paths.top
    length = paths.distance[goals[:, 0], goals[:, 1]]
    steps = max(2, int(math.ceil(2.0 * spacing / top.cell_size)) + 1)
    fractions = np.arange(steps, 0, -1) / steps  # farthest first
    out = np.zeros((n, count, 2))
    pulled = 0
    column = np.arange(count)
    # The open paths: their rows, first waypoint still to place, and the position and arc before it.
    rows = np.arange(n)
    first = np.zeros(n, dtype=np.int64)
    previous_xy = np.broadcast_to(paths.start_xy, (n, 2)).copy()
    previous_arc = np.zeros(n)
    while len(rows):  # one round per pull-back along a path, not per path or waypoint
        r = len(rows)
        ends = length[rows]
        # Arcs without a pull-back: spacing added waypoint by waypoint (the same floating-point
        # sums as the recursion), clipped to the path's length.
        arcs = np.empty((r, count))
        total = previous_arc
        for k in range(count):  # the P waypoints of the horizon
            total = np.where(k >= first, total + spacing, total)
            arcs[:, k] = np.minimum(total, ends)
        points = paths.points_at(goals[rows], arcs)  # [R, P, 2]
        starts = np.concatenate([points[:, :1], points[:, :-1]], axis=1)  # chord starts
        starts[np.arange(r), first] = previous_xy
        todo = column[None] >= first[:, None]
        clear = np.ones((r, count), dtype=bool)
        groups = [(paths.mask, todo)] if paths.first_segment_mask is paths.mask else [
            (paths.first_segment_mask, todo & (column[None] == 0)), (paths.mask, todo & (column[None] > 0))]
        for mask, chords in groups:
            if chords.any():
                clear[chords] = segments_clear(mask, top.lower, top.cell_size, starts[chords], points[chords])
        cut = ~clear
        bad = np.where(cut.any(axis=1), np.argmax(cut, axis=1), count)  # first chord that cuts a corner
        keep = todo & (column[None] < bad[:, None])
        placed, at = np.nonzero(keep)
        out[rows[placed], at] = points[placed, at]
        hit = np.flatnonzero(bad < count)
        if len(hit) == 0:
            break
        k = bad[hit]
        from_xy = starts[hit, k]
        from_arc = np.where(k == first[hit], previous_arc[hit], arcs[hit, np.maximum(k - 1, 0)])
        # Chords that cut a corner: the farthest clear point on a grid of shorter arcs.
        grid = np.minimum(from_arc[:, None] + spacing * fractions[None, 1:], ends[hit, None])
        candidates = paths.points_at(goals[rows[hit]], grid)  # [B, S - 1, 2]
        ok = np.zeros((len(hit), steps - 1), dtype=bool)
        for mask, which in ((paths.first_segment_mask, k == 0), (paths.mask, k > 0)):
            if which.any():
                ends_b = candidates[which]
                starts_b = np.broadcast_to(from_xy[which, None], ends_b.shape)
                ok[which] = segments_clear(mask, top.lower, top.cell_size, starts_b.reshape(-1, 2),
                                           ends_b.reshape(-1, 2)).reshape(-1, steps - 1)
        found = ok.any(axis=1)
        best = np.argmax(ok, axis=1)
        picked = np.arange(len(hit))
        # Staying put is always clear.
        arc = np.where(found, grid[picked, best], from_arc)
        point = np.where(found[:, None], candidates[picked, best], from_xy)
        out[rows[hit], k] = point
        pulled += len(hit)
        going = k + 1 < count
        rows, first = rows[hit[going]], k[going] + 1
        previous_xy, previous_arc = point[going], arc[going]
    return out, pulled
