"""2D occupancy of a scene at the robot's radius, and shortest collision-free paths over it.

The grid covers the scene's ground-plane bounds with square cells of `resolution` metres; cell
(iy, ix) has its centre at origin + ((ix + 0.5), (iy + 0.5)) * resolution. A cell is free when
the exact clearance of its centre to every footprint it is built from in the robot's height
band is larger than the robot radius (the disc robot centred there touches nothing).
`Scene.occupancy` builds it from the layout footprints (whole-object boxes), a conservative
superset of what the robot collides with (`Scene.clearance`, objects' parts).

Paths: 8-connected grid graph over free cells, edge lengths = centre distances (resolution or
resolution * sqrt(2)); a diagonal step needs both cells it cuts past to be free, so paths do
not squeeze between two diagonal obstacles. Shortest paths are scipy's Dijkstra over the sparse
graph, built with vectorised numpy (no per-cell Python).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

_SQRT2 = float(np.sqrt(2.0))


def grid_graph(mask: np.ndarray, cell_size: float) -> csr_matrix:
    """Directed CSR graph [n0 * n1, n0 * n1] over the cells of `mask` [n0, n1] (C-order node
    ids), 8-connected without corner cutting, edges both ways, lengths in metres. The planner's
    top-down maps ([nx, ny]) and this module's floor plans ([ny, nx]) share it."""
    mask = np.asarray(mask, dtype=bool)
    nx, ny = mask.shape
    index = np.arange(nx * ny).reshape(nx, ny)
    rows, cols, weights = [], [], []
    for di, dj, length in ((1, 0, 1.0), (0, 1, 1.0), (1, 1, _SQRT2), (1, -1, _SQRT2)):
        i0, i1 = 0, nx - di
        j0, j1 = max(0, -dj), ny - max(0, dj)
        a = mask[i0:i1, j0:j1]
        b = mask[i0 + di:i1 + di, j0 + dj:j1 + dj]
        ok = a & b
        if di and dj:
            ok &= mask[i0 + di:i1 + di, j0:j1] & mask[i0:i1, j0 + dj:j1 + dj]
        src = index[i0:i1, j0:j1][ok]
        dst = index[i0 + di:i1 + di, j0 + dj:j1 + dj][ok]
        rows += [src, dst]
        cols += [dst, src]
        weights += [np.full(src.shape[0] * 2, length * cell_size)]
    return csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))), shape=(nx * ny, nx * ny))


@dataclass
class OccupancyGrid:
    """Ground-plane occupancy for a disc robot.

    Attributes:
        origin: (x, y) of the grid's lower corner, metres.
        resolution: cell size, metres.
        clearance: [ny, nx] distance from each cell centre to the nearest obstacle, metres
            (negative inside obstacles, inf if there is none).
        radius: robot radius used for `free`, metres.
    """

    origin: np.ndarray
    resolution: float
    clearance: np.ndarray
    radius: float
    _graph: object = field(default=None, repr=False)

    @classmethod
    def from_footprints(cls, footprints, lower, upper, resolution: float, radius: float, band) -> "OccupancyGrid":
        """The grid over the box lower / upper [2] (x, y) of the clearances of `footprints`
        (vista.sim.shapes.Footprints) in the height band (z0, z1)."""
        shape = np.maximum(np.ceil((upper - lower) / resolution).astype(int), 1)
        grid = cls(np.asarray(lower, dtype=np.float64), resolution, np.zeros((shape[1], shape[0])), radius)
        centres = grid.cell_centres().reshape(-1, 2)
        grid.clearance = footprints.clearance(centres, band).reshape(shape[1], shape[0])
        return grid

    @property
    def shape(self) -> tuple[int, int]:
        return self.clearance.shape

    @property
    def free(self) -> np.ndarray:
        """[ny, nx] bool: the robot fits with its centre at the cell centre."""
        return self.clearance > self.radius

    def cell_centres(self) -> np.ndarray:
        """[ny, nx, 2] world (x, y) of every cell centre."""
        ny, nx = self.shape
        xs = self.origin[0] + (np.arange(nx) + 0.5) * self.resolution
        ys = self.origin[1] + (np.arange(ny) + 0.5) * self.resolution
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], axis=-1)

    def to_cell(self, xy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(iy [N], ix [N], inside [N]) of world points xy [N, 2]; indices clamped where outside."""
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ny, nx = self.shape
        ix = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        iy = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        return np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1), inside

    def is_free(self, xy) -> np.ndarray:
        """[N] bool: the cell containing each point is free (False outside the grid)."""
        iy, ix, inside = self.to_cell(xy)
        return inside & self.free[iy, ix]

    def _build_graph(self):
        if self._graph is not None:
            return self._graph
        self._graph = grid_graph(self.free, self.resolution)
        return self._graph

    def _source(self, xy, name: str) -> int:
        iy, ix, inside = self.to_cell(xy)
        if not inside[0]:
            raise ValueError(f"{name}: point {list(np.ravel(xy))} lies outside the occupancy grid")
        if not self.free[iy[0], ix[0]]:
            raise ValueError(f"{name}: point {list(np.ravel(xy))} is not in free space (robot radius {self.radius} m)")
        return int(iy[0] * self.shape[1] + ix[0])

    def geodesic(self, xy, return_predecessors: bool = False):
        """Shortest collision-free path length [ny, nx] from the point xy (2,) to every cell.

        inf where unreachable. Raises ValueError if xy is outside the grid or not free.
        With return_predecessors also returns the predecessor index array [ny * nx].
        """
        source = self._source(xy, "start")
        result = dijkstra(self._build_graph(), directed=False, indices=source, return_predecessors=return_predecessors)
        if return_predecessors:
            dist, pred = result
            return dist.reshape(self.shape), pred
        return result.reshape(self.shape)

    def shortest_path(self, start, goal) -> np.ndarray:
        """Waypoints [K, 2] of a shortest collision-free path from start (2,) to goal (2,).

        The first waypoint is `start`, the last `goal`, the others are cell centres. Raises
        ValueError if either end is not free or the goal cannot be reached.
        """
        start = np.asarray(start, dtype=np.float64).reshape(2)
        goal = np.asarray(goal, dtype=np.float64).reshape(2)
        dist, pred = self.geodesic(start, return_predecessors=True)
        target = self._source(goal, "goal")
        if not np.isfinite(dist.reshape(-1)[target]):
            raise ValueError(f"goal: {list(goal)} cannot be reached from start {list(start)}")
        chain = [target]
        while pred[chain[-1]] >= 0:
            chain.append(int(pred[chain[-1]]))
        chain = np.array(chain[::-1])
        centres = self.cell_centres().reshape(-1, 2)[chain]
        return np.concatenate([start[None], centres[1:-1], goal[None]]) if len(chain) > 1 else np.stack([start, goal])
