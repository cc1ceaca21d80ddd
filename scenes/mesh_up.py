"""The up axis of a mesh file for `up="auto"` (`scenes.mesh_frame.resolve_frame`): `guess_up`.

In order: the format's word (glTF; the OBJ / PLY header naming an exporter whose default is
known, `EXPORTER_UP`); the geometry: a piece of furniture rests on its lowest
layer with its centre of mass over it, so when exactly one reading stands stably and the
other topples, that one (`stability`); for furniture, the reading that shows a level top or
seat from above (`level_surface`); then the label's proportions (chairs, stools,
bookshelves, wardrobes, lamps are taller than deep, beds longer than tall; sofas and tables
are not reliable: Poly Haven's sofa_03 and Blend Swap's sofa2 are taller than deep); then
the format's default (OBJ y-up, as Blender, Maya, 3ds Max, SketchUp and Sweet Home 3D export
it; others z-up, as scans and CAD files are). The format's word comes first because the
geometry misreads props and wall-mounted things (ovens, signs, clocks); measured figures:
README, "Loading real furniture meshes".
"""

from __future__ import annotations

import re

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

from scenes.labels import label_class

STABLE_MARGIN = 0.05  # centre of mass this far (fraction of the footprint) inside the base
BASE_LAYER = 0.01  # the resting layer: vertices within 1 % of the height above the lowest
# An upright piece shows a level top or seat from above on at least 30 % of its footprint and
# 1.25 times more than on its back or side (measured on the Blend Swap CC-0 furniture: chairs,
# sofas and beds 42-83 % upright, 0-39 % lying; tables and cabinets 72-96 % upright).
SURFACE_MIN, SURFACE_RATIO, SURFACE_GRID = 0.3, 1.25, 48
MAX_SAMPLES = 200_000  # faces / base vertices the stability test looks at, at most
TALL_KINDS = {"chair", "stool", "bookshelf", "wardrobe", "refridgerator", "lamp"}
LONG_KINDS = {"bed"}

# (formats, pattern in the header comments, up axis, why): exporters' default settings
EXPORTER_UP: tuple[tuple[tuple[str, ...], str, str, str], ...] = (
    ((".obj",), r"\bBlender\b", "y", "Blender's OBJ exporter writes y-up by default"),
    ((".obj",), r"blendswap\.com", "y", "a Blend Swap model: made in Blender, whose OBJ "
                                          "exporter writes y-up by default"),
    ((".obj",), r"3ds ?Max", "y", "3ds Max's OBJ exporter flips to y-up by default"),
    ((".obj",), r"SketchUp|Alias OBJ", "y", "SketchUp's OBJ exporter swaps to y-up by default"),
    ((".obj",), r"Sweet Home 3D", "y", "Sweet Home 3D writes y-up OBJ"),
    ((".obj",), r"Wings ?3D", "y", "Wings 3D is y-up"),
    ((".obj",), r"\bMaya\b|uses \w+ as units", "y", "Maya is y-up"),
    ((".ply", ".stl"), r"\bBlender\b", "z", "Blender's PLY and STL exporters write z-up by "
                                           "default"),
    ((".obj", ".ply", ".off"), r"mikedh/trimesh", "z", "written by trimesh, which writes its "
                                                       "z-up coordinates as they are"),
)


def guess_up(vertices: np.ndarray, faces: np.ndarray, suffix: str, header: str,
             label: str | None, furniture: bool) -> tuple[str, str, str]:
    """(axis, why, how) for `up="auto"` of a file's geometry (`(V, 3)`, `(F, 3)`, file
    coordinates) in the order of the module docstring; `header` its comments
    (`scenes.mesh_frame.file_header`), `furniture` whether it must be a piece of furniture.
    `how` is "format", "header", "geometry", "proportions" or "default"."""
    if suffix in (".gltf", ".glb"):
        return "y", "glTF is y-up by specification", "format"
    for formats, pattern, axis, why in EXPORTER_UP:
        if suffix in formats and re.search(pattern, header, re.IGNORECASE):
            return axis, f"the header names the exporter; {why}", "header"
    stable = {a: stability(vertices, faces, a) for a in ("y", "z")}
    for a, b in (("y", "z"), ("z", "y")):
        if stable[a] > STABLE_MARGIN and stable[b] < 0:
            return a, (f"only {a}-up does it stand stably (centre of mass over its base; "
                       f"{b}-up it would topple)"), "geometry"
    if furniture:
        seen = {a: level_surface(vertices, faces, a) for a in ("y", "z")}
        for a, b in (("y", "z"), ("z", "y")):
            if seen[a] >= SURFACE_MIN and seen[a] >= SURFACE_RATIO * seen[b]:
                return a, (f"it stands stably either way, but only {a}-up does it show a level "
                           f"top or seat from above ({seen[a]:.0%} of the footprint, "
                           f"{b}-up {seen[b]:.0%})"), "geometry"
    kind = label_class(label) if label else None
    ext = np.ptp(vertices, axis=0)
    if kind in TALL_KINDS | LONG_KINDS and abs(ext[1] - ext[2]) > 0.1 * max(ext[1], ext[2]):
        tall = "y" if ext[1] > ext[2] else "z"
        axis = tall if kind in TALL_KINDS else ("z" if tall == "y" else "y")
        shape = "taller than deep" if kind in TALL_KINDS else "longer than tall"
        return axis, f"it stands stably either way, and a {kind} is {shape}", "proportions"
    if suffix == ".obj":
        return "y", ("no exporter named and the shape does not tell; OBJ exporters write "
                     "y-up by default"), "default"
    return "z", (f"no exporter named and the shape does not tell; {suffix.lstrip('.').upper()} "
                 f"files (scans, CAD) are usually z-up"), "default"


def stability(vertices: np.ndarray, faces: np.ndarray, up: str) -> float:
    """How stably the mesh (`(V, 3)`, `(F, 3)`, file coordinates) stands when `up` ("y" or "z")
    is up: the distance of its centre of mass (surface-area weighted) inside the convex hull of
    its resting layer (vertices within `BASE_LAYER` of the height above the lowest), as a
    fraction of the footprint's shorter side; negative outside (it would topple), -1 without
    a base."""
    a, b = (1, 2) if up == "y" else (2, 1)
    v = np.asarray(vertices, float)
    lo, ext = v.min(0), np.ptp(v, axis=0)
    side = min(ext[0], ext[b])
    if side <= 0 or len(faces) == 0:
        return -1.0
    faces = np.asarray(faces)
    faces = faces[::max(1, len(faces) // MAX_SAMPLES)]  # a big scan: a regular subset is enough
    tri = v[faces]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    if area.sum() <= 0:
        return -1.0
    centre = (tri.mean(1) * area[:, None]).sum(0) / area.sum()
    base = v[v[:, a] - lo[a] <= BASE_LAYER * ext[a]][:, [0, b]]
    base = base[::max(1, len(base) // MAX_SAMPLES)]
    try:
        hull = ConvexHull(base)
    except (QhullError, ValueError):  # a point or a line: nothing to stand on
        return -1.0
    # hull.equations rows (nx, ny, offset): n . p + offset <= 0 inside, n outward unit
    inside = -(hull.equations[:, :2] @ centre[[0, b]] + hull.equations[:, 2])
    return float(inside.min() / side)


def level_surface(vertices: np.ndarray, faces: np.ndarray, up: str) -> float:
    """Fraction of the footprint where, seen from above with `up` up, the first surface lies at
    the top (within 5 % of the height: a table top, a cabinet, a stool's seat) or half-way up
    (30-70 %: a seat or a mattress); `SURFACE_GRID`^2 rays (mesh `(V, 3)`, `(F, 3)`, file
    coordinates)."""
    v = np.asarray(vertices, float)
    if up == "y":
        v = v[:, [0, 2, 1]]  # a mirror, not a rotation: the height map does not mind
    mesh = trimesh.Trimesh(v, faces, process=False)
    lo, hi = mesh.bounds
    if hi[2] - lo[2] <= 0:
        return 0.0
    n = SURFACE_GRID
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n))
    origins = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, hi[2] + 1.0)]
    loc, _, _ = mesh.ray.intersects_location(origins, np.tile([0.0, 0.0, -1.0], (n * n, 1)),
                                             multiple_hits=False)
    rel = (loc[:, 2] - lo[2]) / (hi[2] - lo[2])
    return float(((rel > 0.95) | ((rel > 0.3) & (rel < 0.7))).sum() / (n * n))
