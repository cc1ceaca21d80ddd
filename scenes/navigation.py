"""Floor occupancy at body height and A* paths.

Grid. `OccupancyGrid` covers the floor's xy bounds (plus a cell) at `resolution` m, indexed
`[iy, ix]` (row = y); cell `[iy, ix]` has its centre at `origin + (ix + 0.5, iy + 0.5) * res`.
A cell is an *obstacle* when geometry other than the floor (instances labelled "floor" / NYU40 2)
reaches into the body-height band `z_band` above it, or when no floor lies under it (outside the
room). Triangles are rasterised, not sampled at random: each one meeting the band is covered by
a barycentric lattice with at most `resolution / 2` spacing along its edges, and lattice points
in the band mark their cells (deterministic; timings: README, "Scenes and scoring"). Holes
inside the floor footprint (scans lack floor under furniture) are filled. Instance OBBs are not
used: a scanned wall instance's box spans the room.

Margin. `clearance` is the distance (m) from each cell centre to the nearest obstacle-cell centre
(scipy's exact Euclidean distance transform). A cell is *blocked* when `clearance < margin +
resolution / sqrt(2)`: the extra half cell diagonal accounts for geometry anywhere inside its
obstacle cell, so every free cell centre is at least `margin` (the body radius) from all
rasterised geometry (how close smoothed paths between centres come: README, "Scenes and
scoring"). Only the floor plane z = 0 is walkable (no stairs or raised levels).

Planning. `plan_path` runs A* on free cells (8-connected, no corner cutting, octile heuristic,
heapq), shortcuts the cell path by line of sight on the grid (checked at 1/8-cell steps), and
resamples it at even arc-length steps; its first and last points are the exact start and goal.

Approach poses next to objects (`approach_pose`, `object_front`) and the yaw helpers (`heading`,
`yaw_of`) live in `scenes.approach`, one floor up (it imports this module).
"""

from __future__ import annotations

import heapq
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml
from scipy import ndimage

from msq_hsi.paths import config_file

if TYPE_CHECKING:
    from scenes.scene import Scene

FLOOR_NYU40 = 2
SQRT2 = math.sqrt(2.0)


class NavigationError(ValueError):
    """A grid that cannot be built (no floor) or an approach pose that cannot be found."""


class NoPathError(NavigationError):
    """No free path; `blocked` is "start", "goal", "both" or None (free but not connected)."""

    def __init__(self, message: str, blocked: str | None = None) -> None:
        super().__init__(message)
        self.blocked = blocked


@dataclass
class NavigationConfig:
    """configs/navigation/*.yaml (hydra group `navigation`): grid `resolution` (m), body-height
    `z_band` (m above the floor), body radius `margin` (m), approach distances from the target's
    OBB edge (m) for standing and for sitting, and the `path_spacing` (m) of planned paths."""

    resolution: float = 0.05
    z_band: list[float] = field(default_factory=lambda: [0.1, 1.7])
    margin: float = 0.2
    stand_distance: float = 0.6
    sit_distance: float = 0.35
    path_spacing: float = 0.1

    def __post_init__(self) -> None:
        self.z_band = [float(v) for v in self.z_band]
        if len(self.z_band) != 2 or not self.z_band[0] < self.z_band[1]:
            raise NavigationError(f"z_band must be [low, high] with low < high, got {self.z_band}")
        for name in ("resolution", "stand_distance", "sit_distance", "path_spacing", "margin"):
            value = float(getattr(self, name))
            if not (value >= 0 if name == "margin" else value > 0):
                raise NavigationError(f"{name} must be {'>= 0' if name == 'margin' else 'positive'}"
                                      f", got {value}")

    @classmethod
    def load(cls, source: str | os.PathLike | Mapping[str, Any] = "default") -> NavigationConfig:
        """From a built-in name (configs/navigation/<name>.yaml), a YAML path, or a mapping (e.g.
        a hydra `cfg.navigation`); unknown keys are an error."""
        if not isinstance(source, Mapping):
            path = Path(source)
            if not path.suffix and not path.exists():
                path = config_file("navigation", f"{source}.yaml")
            if not path.is_file():
                raise NavigationError(f"navigation config {str(source)!r} not found ({path})")
            source = yaml.safe_load(path.read_text()) or {}
            if not isinstance(source, Mapping):
                raise NavigationError(f"{path}: expected a YAML mapping")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(source) - known)
        if unknown:
            raise NavigationError(f"unknown navigation config keys {unknown}; "
                                  f"known: {sorted(known)}")
        return cls(**dict(source))


# -- rasterisation ----------------------------------------------------------------------------
def _lattice(n: int) -> np.ndarray:
    """Barycentric weights `(K, 3)` of a triangle lattice with n steps per edge."""
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
    keep = i + j <= n
    a, b = i[keep] / n, j[keep] / n
    return np.stack([a, b, 1.0 - a - b], axis=1)


def _rasterise(triangles: np.ndarray, step: float, budget: int = 2_000_000):
    """Yield points `(P, 3)` covering `triangles` `(F, 3, 3)` with spacing <= `step` along each
    edge; triangles are grouped by lattice size so each group is one batched matmul."""
    if len(triangles) == 0:
        return
    edges = np.linalg.norm(triangles - np.roll(triangles, 1, axis=1), axis=2).max(axis=1)
    steps = np.maximum(1, np.ceil(edges / step)).astype(np.int64)
    for n in np.unique(steps):
        weights = _lattice(int(n))
        group = triangles[steps == n]
        chunk = max(1, budget // len(weights))
        for k in range(0, len(group), chunk):
            yield np.matmul(weights, group[k:k + chunk]).reshape(-1, 3)  # (F, K, 3)


def _floor_faces(scene: Scene) -> np.ndarray:
    """Face indices of floor instances; without any, the upward faces lying at z ~ 0."""
    floors = [i.faces for i in scene.instances if i.nyu40 == FLOOR_NYU40 or i.label == "floor"]
    if floors:
        return np.concatenate(floors)
    mesh = scene.mesh
    low = np.abs(mesh.vertices[mesh.faces][:, :, 2]).max(axis=1) < 0.05
    return np.flatnonzero(low & (mesh.face_normals[:, 2] > 0.9))


@dataclass(eq=False)
class OccupancyGrid:
    """Floor occupancy at body height; see the module docstring for conventions.

    `obstacle` `(H, W)` bool: geometry in the band or no floor; `clearance` `(H, W)` float m to
    the nearest obstacle cell centre; `blocked` `(H, W)` bool where a body centre may not be;
    `origin` `(2,)` xy of cell [0, 0]'s lower-left corner."""

    obstacle: np.ndarray
    origin: np.ndarray
    resolution: float
    margin: float
    clearance: np.ndarray = field(init=False, repr=False)
    blocked: np.ndarray = field(init=False, repr=False)
    free: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.obstacle = np.asarray(self.obstacle, dtype=bool)
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(2)
        if self.obstacle.any():
            self.clearance = ndimage.distance_transform_edt(~self.obstacle) * self.resolution
        else:  # nothing to avoid anywhere
            self.clearance = np.full(self.obstacle.shape, np.inf)
        self.blocked = self.obstacle | (self.clearance < self.threshold)
        self.free = ~self.blocked

    @property
    def threshold(self) -> float:
        """Smallest free clearance: `margin` plus half a cell diagonal."""
        return self.margin + self.resolution / SQRT2

    @property
    def shape(self) -> tuple[int, int]:
        return self.obstacle.shape  # type: ignore[return-value]

    @classmethod
    def from_scene(cls, scene: Scene, resolution: float | None = None,
                   z_band: tuple[float, float] | None = None, margin: float | None = None, *,
                   config: NavigationConfig | None = None) -> OccupancyGrid:
        """Rasterise `scene` (arguments override `config`, itself defaulting to
        configs/navigation/default.yaml's values). Raises `NavigationError` without a floor."""
        given = {"resolution": resolution, "margin": margin,
                 "z_band": None if z_band is None else list(z_band)}
        cfg = replace(config or NavigationConfig(),  # replace() re-validates the values
                      **{k: v for k, v in given.items() if v is not None})
        res, margin, (z_lo, z_hi) = float(cfg.resolution), float(cfg.margin), cfg.z_band
        tris = np.asarray(scene.mesh.triangles, dtype=np.float64)
        is_floor = np.zeros(len(tris), dtype=bool)
        is_floor[_floor_faces(scene)] = True
        if not is_floor.any():
            raise NavigationError(f"scene {scene.name!r} has no floor: no instance labelled floor "
                                  "(NYU40 2) and no upward faces at z = 0")
        # the floor's footprint from its upward faces (a slab's underside would double the work)
        up = is_floor & (np.asarray(scene.mesh.face_normals)[:, 2] > 0.5)
        footprint = tris[up] if up.any() else tris[is_floor]
        floor_xy = footprint[:, :, :2].reshape(-1, 2)
        origin = np.floor(floor_xy.min(0) / res) * res - res
        shape = (np.ceil((floor_xy.max(0) - origin) / res).astype(int) + 1)[::-1]

        def mark(triangles: np.ndarray, band: tuple[float, float]) -> np.ndarray:
            out = np.zeros(shape, dtype=bool)
            for pts in _rasterise(triangles, res / 2):
                pts = pts[(pts[:, 2] >= band[0]) & (pts[:, 2] <= band[1])]
                cell = np.floor((pts[:, :2] - origin) / res).astype(np.int64)
                ok = (cell >= 0).all(1) & (cell[:, 0] < shape[1]) & (cell[:, 1] < shape[0])
                out[cell[ok, 1], cell[ok, 0]] = True
            return out

        floor = ndimage.binary_fill_holes(mark(footprint, (-np.inf, np.inf)))
        z = tris[:, :, 2]
        in_band = ~is_floor & (z.max(1) >= z_lo) & (z.min(1) <= z_hi)
        hit = mark(tris[in_band], (z_lo, z_hi))
        return cls(obstacle=hit | ~floor, origin=origin, resolution=res, margin=margin)

    # -- coordinates ------------------------------------------------------------------------
    def cell_of(self, xy: np.ndarray) -> np.ndarray:
        """Integer cells `(..., 2)` as (iy, ix) of points `(..., 2)` (possibly outside)."""
        ixy = np.floor((np.asarray(xy, dtype=np.float64) - self.origin) / self.resolution)
        return ixy.astype(np.int64)[..., ::-1]

    def centre_of(self, cells: np.ndarray) -> np.ndarray:
        """Cell centres `(..., 2)` xy of cells `(..., 2)` (iy, ix)."""
        cells = np.asarray(cells, dtype=np.float64)
        return self.origin + (cells[..., ::-1] + 0.5) * self.resolution

    def _lookup(self, array: np.ndarray, xy: np.ndarray, outside: Any) -> np.ndarray:
        cells = self.cell_of(np.atleast_2d(xy))
        ok = (cells >= 0).all(-1) & (cells[:, 0] < self.shape[0]) & (cells[:, 1] < self.shape[1])
        out = np.full(len(cells), outside, dtype=array.dtype)
        out[ok] = array[cells[ok, 0], cells[ok, 1]]
        return out

    def is_free(self, xy: np.ndarray) -> np.ndarray:
        """`(N,)` bool for points `(N, 2)`: inside the grid and in a free cell."""
        return self._lookup(self.free, xy, False)

    def clearance_at(self, xy: np.ndarray) -> np.ndarray:
        """`(N,)` clearance (m) of the cells under points `(N, 2)` (0 outside the grid)."""
        return self._lookup(self.clearance, xy, 0.0)

    def nearest_free(self, xy: np.ndarray, max_distance: float = np.inf) -> np.ndarray:
        """Centre `(2,)` of the free cell nearest to `xy`; `NavigationError` beyond
        `max_distance` or when nothing is free."""
        free = np.argwhere(self.free)
        if len(free) == 0:
            raise NavigationError("the grid has no free cell")
        centres = self.centre_of(free)
        dist = np.linalg.norm(centres - np.asarray(xy, dtype=np.float64)[:2], axis=1)
        k = int(np.argmin(dist))
        if dist[k] > max_distance:
            raise NavigationError(f"no free cell within {max_distance} m of {xy}")
        return centres[k]

    def region_of(self, xy: np.ndarray) -> np.ndarray:
        """`(H, W)` bool: the free cells connected (8-connectivity) to the cell under `xy`."""
        if not self.is_free(xy)[0]:
            return np.zeros(self.shape, dtype=bool)
        labels, _ = ndimage.label(self.free, structure=np.ones((3, 3)))
        iy, ix = self.cell_of(np.asarray(xy, dtype=np.float64)[:2])
        return labels == labels[iy, ix]

    def segment_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Line of sight: `(M,)` bool, whether each segment a `(2,)` -> b[m] `(M, 2)` crosses only
        free cells (sampled at 1/8 cell steps, ends included)."""
        a = np.asarray(a, dtype=np.float64)
        b = np.atleast_2d(np.asarray(b, dtype=np.float64))
        count = np.ceil(np.linalg.norm(b - a, axis=1) / (self.resolution / 8)).astype(int) + 1
        seg = np.repeat(np.arange(len(b)), count)
        t = (np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)) / np.repeat(
            np.maximum(count - 1, 1), count)
        pts = a + t[:, None] * (b[seg] - a)
        ok = np.ones(len(b), dtype=bool)
        np.logical_and.at(ok, seg, self.is_free(pts))
        return ok


# -- planning ---------------------------------------------------------------------------------
def _astar(free: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> list[int] | None:
    """Cell path (flat indices into the 1-padded grid) from start to goal, or None."""
    padded = np.pad(free, 1, constant_values=False)
    width = padded.shape[1]
    passable = padded.ravel().tolist()
    s = (int(start[0]) + 1) * width + int(start[1]) + 1
    g = (int(goal[0]) + 1) * width + int(goal[1]) + 1
    gy, gx = divmod(g, width)
    moves = [(-width, 1.0, 0), (width, 1.0, 0), (-1, 1.0, 0), (1, 1.0, 0)]
    # diagonals carry their two orthogonal neighbours: both must be free (no corner cutting)
    moves += [(dy * width + dx, SQRT2, (dy * width, dx)) for dy in (-1, 1) for dx in (-1, 1)]
    cost = {s: 0.0}
    parent = {s: -1}
    closed = bytearray(len(passable))
    heap = [(0.0, 0.0, s)]
    while heap:
        _, _, cur = heapq.heappop(heap)
        if cur == g:
            path = [cur]
            while parent[path[-1]] != -1:
                path.append(parent[path[-1]])
            return path[::-1]
        if closed[cur]:
            continue
        closed[cur] = 1
        base = cost[cur]
        for offset, step, corner in moves:
            nxt = cur + offset
            if not passable[nxt] or closed[nxt]:
                continue
            if corner and not (passable[cur + corner[0]] and passable[cur + corner[1]]):
                continue
            new = base + step
            if new < cost.get(nxt, math.inf):
                cost[nxt] = new
                parent[nxt] = cur
                ny, nx = divmod(nxt, width)
                dy, dx = abs(ny - gy), abs(nx - gx)
                h = dx + dy + (SQRT2 - 2.0) * min(dx, dy)  # octile distance
                heapq.heappush(heap, (new + h, h, nxt))
    return None


def _shortcut(grid: OccupancyGrid, points: np.ndarray) -> np.ndarray:
    """Line-of-sight shortcutting: from each kept vertex jump to the farthest visible one."""
    kept = [0]
    while kept[-1] < len(points) - 1:
        i = kept[-1]
        visible = grid.segment_free(points[i], points[i + 1:])
        visible[0] = True  # neighbouring cells of an A* path are always mutually visible
        kept.append(i + 1 + int(np.flatnonzero(visible).max()))
    return points[kept]


def path_length(path: np.ndarray) -> float:
    """Polyline length (m) of `path` `(N, 2|3)`."""
    return float(np.linalg.norm(np.diff(np.asarray(path, np.float64), axis=0), axis=1).sum())


def resample_path(path: np.ndarray, spacing: float) -> np.ndarray:
    """`path` `(N, D)` resampled at equal arc-length steps of at most `spacing` (both ends kept)."""
    path = np.asarray(path, dtype=np.float64)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    if arc[-1] == 0:
        return path[:1].copy()
    n = max(1, int(np.ceil(arc[-1] / spacing - 1e-9)))
    s = np.linspace(0.0, arc[-1], n + 1)
    return np.stack([np.interp(s, arc, path[:, d]) for d in range(path.shape[1])], axis=1)


def plan_path(grid: OccupancyGrid, start_xy: np.ndarray, goal_xy: np.ndarray, *,
              spacing: float | None = 0.1, smooth: bool = True) -> np.ndarray:
    """A collision-free path `(N, 2)` from `start_xy` to `goal_xy` (both exact end points):
    A* on the grid, line-of-sight shortcutting (`smooth`), resampled at `spacing` m (None keeps
    the vertices). Raises `NoPathError` naming a blocked start or goal, or saying they are not
    connected."""
    start = np.asarray(start_xy, dtype=np.float64)[:2]
    goal = np.asarray(goal_xy, dtype=np.float64)[:2]
    free = grid.is_free(np.stack([start, goal]))
    if not free.all():
        parts = [f"{name} ({xy[0]:.2f}, {xy[1]:.2f}) is blocked (clearance "
                 f"{grid.clearance_at(xy)[0]:.2f} m < {grid.threshold:.2f} m, or outside the room)"
                 for name, xy, ok in (("start", start, free[0]), ("goal", goal, free[1])) if not ok]
        which = "both" if not free.any() else ("start" if not free[0] else "goal")
        raise NoPathError("no path: " + "; ".join(parts), blocked=which)
    cells = _astar(grid.free, tuple(grid.cell_of(start)), tuple(grid.cell_of(goal)))
    if cells is None:
        raise NoPathError(f"no path: the goal ({goal[0]:.2f}, {goal[1]:.2f}) is not reachable "
                          f"from the start ({start[0]:.2f}, {start[1]:.2f}); both are free but "
                          "lie in separate free regions", blocked=None)
    width = grid.shape[1] + 2
    iy, ix = np.divmod(np.asarray(cells), width)
    points = grid.centre_of(np.stack([iy - 1, ix - 1], axis=1))
    points[0], points[-1] = start, goal
    if len(points) == 1:
        points = np.stack([start, goal])
    if smooth:
        points = _shortcut(grid, points)
    return points if spacing is None else resample_path(points, spacing)
