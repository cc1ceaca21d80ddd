"""`SceneQuery`: ray casts, supporting-surface heights, inside tests, distances and line of sight
on a scene mesh, all backed by Embree.

Which engine answers what, and why (speeds: tools/bench_scoring.py, figures in README, "Scenes
and scoring"):
- ray casts: Open3D's `RaycastingScene` (Embree 3 inside) by default. It casts more rays per
  second than trimesh's embreex intersector and builds its BVH faster, because it returns the
  distance, face and normal of the first hit in one C++ call, where trimesh needs a second pass
  in Python to turn face hits into locations. `engine="embree"` (trimesh + embreex) and
  `engine="python"` (trimesh's pure-NumPy `ray_triangle`, far slower) remain selectable.
- closest points and distances: Open3D only (a BVH closest-point query in C++; trimesh's
  `proximity` is much slower).
- inside tests: ray parity with Open3D's `list_intersections`, counted per connected shell so that
  furniture built from overlapping closed primitives (a seat box with legs pushed into it) is
  still answered correctly, where a parity count over the whole mesh would call the overlap empty.

Shapes: points `(N, 3)`, xy points `(N, 2)`; everything returns arrays over N. Open3D computes in
float32, which is exact to about a micrometre at room scale.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import trimesh

ENGINES = ("open3d", "embree", "python")
# a fixed direction no axis-aligned edge lies along, for the parity rays of `inside`
_PARITY_DIRECTIONS = np.array([[0.5773, 0.5774, 0.5774], [-0.6, 0.48, 0.64], [0.36, -0.8, 0.48]])


class QueryError(ValueError):
    """An argument of a `SceneQuery` method with the wrong shape, type or value."""


def _points(value: Any, name: str, dims: tuple[int, ...] = (3,)) -> np.ndarray:
    """`value` as float64 `(N, d)` with d in `dims`, or a `QueryError` saying what is wrong."""
    arr = np.asarray(value)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise QueryError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim != 2 or arr.shape[1] not in dims:
        want = " or ".join(f"(N, {d})" for d in dims)
        raise QueryError(f"{name}: expected shape {want}, got {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if not np.isfinite(arr).all():
        row = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise QueryError(f"{name}: contains NaN or inf (row {row})")
    return arr


@dataclass
class RayHits:
    """First hits of N rays: `distance` `(N,)` along the unit direction (inf for a miss), `face`
    `(N,)` int64 (-1 for a miss), `point` `(N, 3)` and `normal` `(N, 3)` of the hit face (NaN
    for a miss)."""

    distance: np.ndarray
    face: np.ndarray
    point: np.ndarray
    normal: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return np.isfinite(self.distance)


class SceneQuery:
    """Geometric queries on one triangle mesh (a whole scene or one object), z-up, metres."""

    def __init__(self, mesh: trimesh.Trimesh, engine: str = "open3d") -> None:
        if not isinstance(mesh, trimesh.Trimesh):
            raise QueryError(f"expected a trimesh.Trimesh, got {type(mesh).__name__}")
        if len(mesh.faces) == 0:
            raise QueryError("the mesh has no faces")
        if engine not in ENGINES:
            raise QueryError(f"unknown ray engine {engine!r}; one of {ENGINES}")
        if engine == "embree" and not trimesh.ray.has_embree:
            raise QueryError("engine='embree' needs the embreex package (pip install embreex)")
        self.mesh = mesh
        self.engine = engine
        self._o3d: Any = None
        self._tri: Any = None
        self._vertex_normals: np.ndarray | None = None
        # inside() on this query's own mesh: its shells and their Open3D scene, built once
        self._own_shells: list[trimesh.Trimesh] | None = None
        self._own_shell_scene: Any = None

    def __repr__(self) -> str:
        return f"SceneQuery({len(self.mesh.faces)} faces, engine={self.engine!r})"

    # -- engines ------------------------------------------------------------------------------
    @property
    def raycasting_scene(self) -> Any:
        """The Open3D `RaycastingScene` of the mesh (built on first use; its BVH is built lazily
        by Open3D on the first query)."""
        if self._o3d is None:
            self._o3d = _o3d_scene([self.mesh])
        return self._o3d

    @property
    def intersector(self) -> Any:
        """trimesh's ray intersector for `engine` "embree" (embreex) or "python"."""
        if self._tri is None:
            if self.engine == "python":
                from trimesh.ray.ray_triangle import RayMeshIntersector
            else:
                from trimesh.ray.ray_pyembree import RayMeshIntersector
            self._tri = RayMeshIntersector(self.mesh)
        return self._tri

    # -- rays -----------------------------------------------------------------------------------
    def cast(self, origins: Any, directions: Any, max_distance: float = np.inf) -> RayHits:
        """First hit of each ray `origins` `(N, 3)` + t * `directions` `(N, 3)` (normalised here;
        zero directions are an error), ignoring hits farther than `max_distance`."""
        o = _points(origins, "origins")
        d = _points(directions, "directions")
        if len(o) != len(d):
            raise QueryError(f"origins {o.shape} and directions {d.shape} differ in length")
        norm = np.linalg.norm(d, axis=1)
        if (norm == 0).any():
            raise QueryError(f"directions: row {int(np.argmin(norm))} is zero")
        d = d / norm[:, None]
        if self.engine == "open3d":
            dist, face = self._cast_o3d(o, d)
        else:
            dist, face = self._cast_trimesh(o, d)
        miss = ~np.isfinite(dist) | (dist > max_distance)
        dist[miss] = np.inf
        face[miss] = -1
        point = np.where(miss[:, None], np.nan, o + d * np.where(miss, 0.0, dist)[:, None])
        normal = np.full((len(o), 3), np.nan)
        normal[~miss] = self.mesh.face_normals[face[~miss]]
        return RayHits(distance=dist, face=face, point=point, normal=normal)

    def _cast_o3d(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        import open3d as o3d

        rays = o3d.core.Tensor(np.hstack([o, d]).astype(np.float32))
        out = self.raycasting_scene.cast_rays(rays)
        dist = out["t_hit"].numpy().astype(np.float64)
        face = out["primitive_ids"].numpy().astype(np.int64)
        return dist, face

    def _cast_trimesh(self, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        dist = np.full(len(o), np.inf)
        face = np.full(len(o), -1, dtype=np.int64)
        if len(o) == 0:
            return dist, face
        loc, ray, tri = self.intersector.intersects_location(o, d, multiple_hits=False)
        if len(ray):
            dist[ray] = np.einsum("ij,ij->i", loc - o[ray], d[ray])
            face[ray] = tri
        return dist, face

    def floor_height(self, points: Any, max_z: Any = None, default: float = np.nan) -> np.ndarray:
        """Height `(N,)` of the supporting surface under `points` `(N, 2)` or `(N, 3)`: the first
        surface met by a ray cast straight down from `max_z` (a scalar or `(N,)`; default: 1 m
        above the mesh), so surfaces above `max_z` are ignored. The z of xyz points is not used:
        to find what a foot stands on, pass `max_z=feet[:, 2] + step`. `default` where the ray
        meets nothing."""
        p = _points(points, "points", dims=(2, 3))
        top = float(self.mesh.bounds[1, 2]) + 1.0
        z0 = np.broadcast_to(np.asarray(top if max_z is None else max_z, np.float64), (len(p),))
        if not np.isfinite(z0).all():
            raise QueryError("max_z: contains NaN or inf")
        origins = np.column_stack([p[:, :2], z0])
        down = np.broadcast_to(np.array([0.0, 0.0, -1.0]), origins.shape)
        hits = self.cast(origins, down)
        return np.where(hits.hit, z0 - hits.distance, default)

    def line_of_sight(self, a: Any, b: Any, margin: float = 1e-3) -> np.ndarray:
        """`(N,)` True where the segment from `a[i]` to `b[i]` (both `(N, 3)`) crosses no surface,
        ignoring `margin` metres at each end (so points that lie on a surface can see each
        other)."""
        a, b = _points(a, "a"), _points(b, "b")
        if a.shape != b.shape:
            raise QueryError(f"a {a.shape} and b {b.shape} differ in shape")
        vec = b - a
        length = np.linalg.norm(vec, axis=1)
        unit = np.divide(vec, length[:, None], out=np.zeros_like(vec), where=length[:, None] > 0)
        shrink = np.minimum(margin, length / 2)[:, None]
        start, stop = a + unit * shrink, b - unit * shrink
        if self.engine != "open3d":
            seg = np.linalg.norm(stop - start, axis=1)
            ok = seg > 0
            clear = np.ones(len(a), dtype=bool)
            if ok.any():
                hits = self.cast(start[ok], (stop - start)[ok], max_distance=np.inf)
                clear[ok] = ~(hits.distance < seg[ok])
            return clear
        import open3d as o3d

        # direction = the whole segment, so t in [0, 1] spans it exactly
        rays = o3d.core.Tensor(np.hstack([start, stop - start]).astype(np.float32))
        occluded = self.raycasting_scene.test_occlusions(rays, tnear=0.0, tfar=1.0).numpy()
        return ~occluded.astype(bool) | (length <= 2 * margin)

    # -- distances ------------------------------------------------------------------------------
    def closest_points(self, points: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Closest surface point `(N, 3)`, its face `(N,)` and its barycentric weights `(N, 3)`
        (of the face's vertices 0, 1, 2) for `points` `(N, 3)`."""
        import open3d as o3d

        p = _points(points, "points")
        out = self.raycasting_scene.compute_closest_points(o3d.core.Tensor(p.astype(np.float32)))
        closest = out["points"].numpy().astype(np.float64)
        face = out["primitive_ids"].numpy().astype(np.int64)
        uv = out["primitive_uvs"].numpy().astype(np.float64)
        # Open3D's uv weight vertices 1 and 2; vertex 0 gets the rest
        bary = np.column_stack([1.0 - uv.sum(1), uv[:, 0], uv[:, 1]])
        return closest, face, bary

    def unsigned_distance(self, points: Any) -> np.ndarray:
        """Distance `(N,)` from `points` `(N, 3)` to the nearest surface point."""
        import open3d as o3d

        p = _points(points, "points")
        d = self.raycasting_scene.compute_distance(o3d.core.Tensor(p.astype(np.float32)))
        return d.numpy().astype(np.float64)

    def signed_distance(self, points: Any, method: str = "normal") -> np.ndarray:
        """Signed distance `(N,)` of `points` `(N, 3)`: positive in free space, negative inside or
        behind a surface (the usual SDF convention; note the body proxy's sign is the other way).

        How the sign is decided:
        - `method="normal"` (default; for non-watertight scans): the sign of (p - c) . n, where c is
          the closest surface point and n the normal there. When c lies inside a face, n is the
          face normal; when c lies on an edge or vertex (barycentric weight < 1e-6), n is the
          barycentric blend of the angle-weighted vertex normals, which is the pseudo-normal that
          makes the sign correct at vertices (Baerentzen & Aanaes 2005) and a close approximation
          on edges. It needs faces oriented outwards (towards the free space), as ScanNet's are;
          holes do not matter, but a point behind a wall of a one-sided scan counts as inside.
        - `method="parity"` (watertight meshes): negative where `inside(points)` is True.
        """
        p = _points(points, "points")
        if method == "parity":
            dist = self.unsigned_distance(p)
            return np.where(self.inside(p), -dist, dist)
        if method != "normal":
            raise QueryError(f"unknown sign method {method!r}; 'normal' or 'parity'")
        closest, face, bary = self.closest_points(p)
        normal = np.asarray(self.mesh.face_normals)[face]
        on_edge = bary.min(axis=1) < 1e-6
        if on_edge.any():
            vn = self._angle_weighted_vertex_normals()[self.mesh.faces[face[on_edge]]]
            normal[on_edge] = np.einsum("nk,nkd->nd", bary[on_edge], vn)
        offset = p - closest
        dist = np.linalg.norm(offset, axis=1)
        side = np.einsum("ij,ij->i", offset, normal)
        return np.where(side < 0, -dist, dist)

    def _angle_weighted_vertex_normals(self) -> np.ndarray:
        if self._vertex_normals is None:
            mesh = self.mesh
            self._vertex_normals = trimesh.geometry.weighted_vertex_normals(
                vertex_count=len(mesh.vertices), faces=mesh.faces,
                face_normals=mesh.face_normals, face_angles=mesh.face_angles)
        return self._vertex_normals

    # -- inside tests ---------------------------------------------------------------------------
    def inside(self, points: Any, mesh: trimesh.Trimesh | None = None,
               require_watertight: bool = True) -> np.ndarray:
        """`(N,)` True where `points` `(N, 3)` lie inside the closed object `mesh` (default: this
        query's mesh), e.g. `scene.instance_mesh(i)` for a piece of furniture.

        Ray parity, per connected shell: a point is inside a shell when a ray from it crosses that
        shell an odd number of times, and inside the object when it is inside any shell; the
        majority of three ray directions decides, against rays that graze an edge. Raises
        `QueryError` for a mesh with open edges unless `require_watertight=False` (then holes make
        the answer unreliable; use `signed_distance` for scans)."""
        p = _points(points, "points")
        own = mesh is None or mesh is self.mesh
        mesh = self.mesh if mesh is None else mesh
        if not isinstance(mesh, trimesh.Trimesh):
            raise QueryError(f"mesh: expected a trimesh.Trimesh, got {type(mesh).__name__}")
        if own:
            if self._own_shells is None:
                self._own_shells = _shells(mesh)
            shells = self._own_shells
        else:
            shells = _shells(mesh)
        if require_watertight:
            open_shells = [k for k, s in enumerate(shells) if not s.is_watertight]
            if open_shells:
                raise QueryError(
                    f"inside() needs a watertight mesh: {len(open_shells)} of {len(shells)} "
                    "connected shells have open edges; use signed_distance() for scans, or "
                    "require_watertight=False")
        if len(p) == 0:
            return np.zeros(0, dtype=bool)
        import open3d as o3d

        if own:
            if self._own_shell_scene is None:
                self._own_shell_scene = _o3d_scene(shells)
            scene = self._own_shell_scene
        else:
            scene = _o3d_scene(shells)
        votes = np.zeros(len(p), dtype=np.int64)
        for direction in _PARITY_DIRECTIONS:
            rays = np.hstack([p, np.broadcast_to(direction, p.shape)]).astype(np.float32)
            hits = scene.list_intersections(o3d.core.Tensor(rays))
            splits = hits["ray_splits"].numpy().astype(np.int64)
            ray = np.repeat(np.arange(len(p)), np.diff(splits))
            shell = hits["geometry_ids"].numpy().astype(np.int64)
            crossings = np.bincount(ray * len(shells) + shell, minlength=len(p) * len(shells))
            votes += (crossings.reshape(len(p), len(shells)) % 2 == 1).any(axis=1)
        return votes >= 2


def _shells(mesh: trimesh.Trimesh) -> list[trimesh.Trimesh]:
    """The connected shells of `mesh`, with coincident vertices merged first (loaders may keep
    per-face vertices, which would make every face its own component)."""
    merged = trimesh.Trimesh(mesh.vertices, mesh.faces, process=True)
    labels = trimesh.graph.connected_component_labels(merged.face_adjacency,
                                                      node_count=len(merged.faces))
    if labels.max() == 0:
        return [merged]
    # one stable sort groups the faces of every shell (ascending, as flatnonzero would)
    order = np.argsort(labels, kind="stable")
    groups = np.split(order, np.flatnonzero(np.diff(labels[order])) + 1)
    return [merged.submesh([faces], append=True, repair=False) for faces in groups]


def _o3d_scene(meshes: list[trimesh.Trimesh]) -> Any:
    """An Open3D `RaycastingScene` with one geometry per mesh (geometry id = list index)."""
    try:
        import open3d as o3d
    except ImportError as err:  # pragma: no cover - open3d is a pinned requirement
        raise ImportError("scenes.query needs open3d for distances and inside tests "
                          "(pip install open3d)") from err
    scene = o3d.t.geometry.RaycastingScene()
    for m in meshes:
        scene.add_triangles(o3d.core.Tensor(np.asarray(m.vertices, np.float32)),
                            o3d.core.Tensor(np.asarray(m.faces, np.uint32)))
    return scene
