"""Real furniture models: the CC0 Poly Haven glTF files in ../shared/data/furniture, and Debian's
`sweethome3d-furniture` libraries when that package is installed.

Every model comes back as one trimesh in the furniture frame of `scenes.furniture`: z-up, metres,
the footprint's centre at the origin, the bottom at z = 0, the front facing +y, with per-vertex
colours (from the diffuse texture sampled at the vertices, or the material colour). Models are
named by source: "polyhaven:sofa_03", "sh3d:<catalog id>" (e.g. "sh3d:Blend Swap CC-0#armchair").

glTF and Sweet Home 3D models are y-up with their front towards +z; `Y_UP_TO_Z_UP` (defined in
`scenes.mesh_io`) is the proper rotation (det +1) taking up to +z and that front to +y:
(x, y, z) -> (-x, z, y). Any other mesh file is read by `load_mesh_file`, with its units and up
axis given or decided by `scenes.mesh_frame` (a furniture size is required).

Sit / lie surfaces of real models are estimated by `estimate_supports`, in metres, with a ray
grid of at most `SUPPORT_MAX_RAYS` rays whatever the model.
"""

from __future__ import annotations

import io
import os
import re
import zipfile
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh

from msq_hsi.paths import DATA_ENV, data_root
from scenes.furniture import Support
from scenes.labels import furniture_kind, label_class, nyu40_id
from scenes.mesh_frame import FURNITURE, report_frame, resolve_frame
from scenes.mesh_io import (
    Y_UP_TO_Z_UP,
    apply_frame,
    check_vertices,
    join_parts,
    mesh_parts,
    open_mesh_file,
)

SH3D_DIR = Path("/usr/share/sweethome3d/furniture")
SH3D_ENV = "MSQ_HSI_SH3D_DIR"  # overrides SH3D_DIR
# Poly Haven model -> the furniture label it gets in a scene
POLYHAVEN: dict[str, str] = {
    "painted_wooden_stool": "stool", "sofa_03": "sofa", "wooden_table_02": "table",
    "wooden_bookshelf_worn": "bookshelf", "painted_wooden_cabinet": "cabinet",
}
# furniture a person sits or lies on, by canonical name (`scenes.labels.label_class`: "couch",
# "Settee_02" -> sofa, "oakChair", "office chair" -> chair), and the height band (m) the seat
# or mattress lies in
_SIT_BAND = {"chair": (0.3, 0.8), "armchair": (0.3, 0.6), "sofa": (0.3, 0.6),
             "stool": (0.3, 0.9), "bench": (0.3, 0.6), "toilet": (0.3, 0.55), "bed": (0.25, 0.9)}
_LIE = {"sofa", "bed"}
# The support ray grid: 2 cm (a seat cushion's resolution) up to SUPPORT_MAX_RAYS rays; a bigger
# footprint gets a coarser grid, sqrt(area / SUPPORT_MAX_RAYS), so a 2.3 x 2 m bed is still cast
# at 2 cm (11 500 rays) and a 20 x 20 m footprint at 14 cm. Each ray is one embree query.
SUPPORT_STEP = 0.02
SUPPORT_MAX_RAYS = 20_000


class ModelNotAvailable(FileNotFoundError):
    """A model source that is not on this machine (folder absent, package not installed)."""


# -- meshes from files ----------------------------------------------------------------------------
def to_colored_mesh(obj: trimesh.Scene | trimesh.Trimesh) -> trimesh.Trimesh:
    """One mesh with per-vertex RGBA colours from a loaded scene or mesh: node transforms
    applied, textures sampled at the vertices (`scenes.loaders.vertex_colours`; grey when there
    is no colour), geometry without faces dropped. Raises ValueError when there are no faces."""
    parts, _ = mesh_parts(obj if isinstance(obj, trimesh.Scene) else trimesh.Scene(obj))
    if not parts:
        raise ValueError("the model has no triangle faces")
    vertices, faces, colours = join_parts(parts)
    return trimesh.Trimesh(vertices, faces, vertex_colors=colours, process=False)


def normalize(mesh: trimesh.Trimesh, up: str = "z") -> trimesh.Trimesh:
    """Rotate a y-up mesh to z-up (`up="y"`), then move it so the footprint's centre (xy
    bounding-box centre) is the origin and its lowest point is at z = 0. In place; returns it."""
    if up not in ("y", "z"):
        raise ValueError(f"up must be 'y' or 'z', got {up!r}")
    if up == "y":
        mesh.apply_transform(Y_UP_TO_Z_UP)
    lo, hi = mesh.bounds
    mesh.apply_translation([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    return mesh


def load_mesh_file(path: str | os.PathLike, up: str = "auto", units: str | float = "auto", *,
                   label: str | None = None,
                   scale: float | tuple[float, float, float] = 1.0) -> trimesh.Trimesh:
    """Any mesh file trimesh reads (PLY, OBJ, GLB/glTF, STL, ...) as one coloured mesh in the
    furniture frame (see `normalize`), in metres; read as `scenes.mesh_io.load_mesh` reads it
    (missing texture files warn with `MissingTextureWarning`, unreadable files are a
    `SceneError`). `up` ("auto", "y", "z") and `units` ("auto", "m", "cm", "mm", "in" or metres
    per file unit) as in `scenes.mesh_frame`; the size once multiplied by `scale` (a layout
    object's) must be a piece of furniture's. `label` (default: the file stem) helps `auto`.
    `metadata["frame"]` holds what was chosen and why."""
    loaded, _ = open_mesh_file(path)
    mesh = to_colored_mesh(loaded)
    check_vertices(mesh.vertices, path)
    frame = resolve_frame(mesh.vertices, mesh.faces, path, units=units, up=up,
                          label=label or Path(path).stem, kinds=(FURNITURE,), scale=scale)
    report_frame(frame, path)
    mesh = trimesh.Trimesh(apply_frame(mesh.vertices, frame), mesh.faces,
                           vertex_colors=mesh.visual.vertex_colors, process=False)
    mesh.metadata["frame"] = frame.to_dict()
    return normalize(mesh, "z")


def support_grid(bounds: np.ndarray) -> tuple[np.ndarray, float]:
    """Ray origins `(N, 2)` (xy, cell centres) over the footprint of `bounds` `(2, 3)` and the
    grid step: `SUPPORT_STEP`, or coarser so that N <= `SUPPORT_MAX_RAYS`."""
    (x0, y0, _), (x1, y1, _) = np.asarray(bounds, float)
    w, d = max(x1 - x0, 1e-9), max(y1 - y0, 1e-9)
    step = max(SUPPORT_STEP, float(np.sqrt(w * d / SUPPORT_MAX_RAYS)))
    nx, ny = max(1, int(w / step + 1e-9)), max(1, int(d / step + 1e-9))  # <= w d / step^2
    while nx * ny > SUPPORT_MAX_RAYS:  # a degenerate side of 1 cell: shrink the other
        nx, ny = (nx - 1, ny) if nx > ny else (nx, ny - 1)
    gx, gy = np.meshgrid(x0 + (np.arange(nx) + 0.5) * w / nx, y0 + (np.arange(ny) + 0.5) * d / ny)
    return np.c_[gx.ravel(), gy.ravel()], step


def estimate_supports(mesh: trimesh.Trimesh, label: str,
                      scale: float | tuple[float, float, float] | np.ndarray = 1.0
                      ) -> list[Support]:
    """Sit/lie surfaces of a real model (furniture frame), from its visible top surface: rays
    cast down on `support_grid` over the footprint (2 cm, at most `SUPPORT_MAX_RAYS` rays) give
    a height map; the seat height is the height in the band of `label`'s kind (`label_class`:
    "couch" -> sofa, 0.3-0.6 m) with the most hits within 3 cm, and the rect is the 2nd-98th
    percentile xy extent of those hits. [] for kinds nobody sits on.

    `scale` (a number or `(3,)`) is the scale the mesh will be placed at: the estimate runs on
    the scaled mesh, so bands and grid are in metres, and the result is given back in the
    mesh's own frame (divided by `scale`)."""
    kind = label_class(label)
    band = _SIT_BAND.get(kind or "")
    if band is None:
        return []
    s3 = np.broadcast_to(np.asarray(scale, float), (3,))
    if not np.allclose(s3, 1.0):
        mesh = trimesh.Trimesh(np.asarray(mesh.vertices) * s3, mesh.faces, process=False)
    xy, _ = support_grid(mesh.bounds)
    top = mesh.bounds[1, 2]
    origins = np.c_[xy, np.full(len(xy), top + 1.0)]
    hits, _, _ = mesh.ray.intersects_location(origins, np.tile([0.0, 0.0, -1.0], (len(xy), 1)),
                                              multiple_hits=False)
    z = hits[:, 2] if len(hits) else np.zeros(0)
    z_in = z[(z >= band[0]) & (z <= band[1])]
    if len(z_in) == 0:
        return []
    candidates = np.arange(band[0], band[1] + 1e-9, 0.01)
    counts = [(np.abs(z_in - c) <= 0.03).sum() for c in candidates]
    near = np.abs(z - candidates[int(np.argmax(counts))]) <= 0.03
    height = float(np.median(z[near]) / s3[2])
    lo = np.percentile(hits[near, :2], 2, axis=0) / s3[:2]
    hi = np.percentile(hits[near, :2], 98, axis=0) / s3[:2]
    rect = (float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1]))
    out = [Support("sit", round(height, 4), tuple(round(v, 4) for v in rect))]  # type: ignore
    if kind in _LIE:
        out.append(Support("lie", out[0].height, out[0].rect))
    return out


def _finish(mesh: trimesh.Trimesh, source: str, label: str) -> trimesh.Trimesh:
    mesh.metadata["model"] = {"source": source, "label": label, "nyu40": nyu40_id(label),
                              "supports": [s.to_dict() for s in estimate_supports(mesh, label)]}
    return mesh


# -- Poly Haven -----------------------------------------------------------------------------------
def polyhaven_models(root: str | os.PathLike | None = None) -> list[str]:
    """Poly Haven models present under `<data root>/furniture` (names without prefix)."""
    folder = data_root(root) / "furniture"
    return [n for n in POLYHAVEN if (folder / f"{n}_1k.gltf").is_file()]


@lru_cache(maxsize=32)
def _polyhaven(name: str, root: str) -> trimesh.Trimesh:
    if name not in POLYHAVEN:
        raise KeyError(f"unknown Poly Haven model {name!r}; known: {sorted(POLYHAVEN)}")
    path = Path(root) / "furniture" / f"{name}_1k.gltf"
    if not path.is_file():
        raise ModelNotAvailable(f"Poly Haven model {name!r} not found at {path} (the shared data "
                                f"folder is absent; set ${DATA_ENV} to point at it)")
    mesh = load_mesh_file(path, up="y", units="m")
    return _finish(mesh, f"polyhaven:{name}", POLYHAVEN[name])


def load_polyhaven(name: str, root: str | os.PathLike | None = None) -> trimesh.Trimesh:
    """A Poly Haven model ("sofa_03", ...) in the furniture frame; `metadata["model"]` holds
    source, label, NYU40 id and the estimated supports. Cached; returns a copy."""
    return _polyhaven(name, str(data_root(root))).copy()


# -- Sweet Home 3D --------------------------------------------------------------------------------
@dataclass(frozen=True)
class SH3DEntry:
    """One catalog entry of a .sh3f library; sizes in centimetres as the catalog gives them."""

    library: str
    id: str
    name: str
    category: str
    model: str  # path of the OBJ inside the zip
    width: float
    depth: float
    height: float
    rotation: tuple[float, ...] | None = None  # modelRotation, 9 numbers, row-major

    @property
    def source(self) -> str:
        return f"sh3d:{self.id}"


def _sh3d_dir(folder: str | os.PathLike | None) -> Path:
    return Path(folder or os.environ.get(SH3D_ENV) or SH3D_DIR)


def sweethome3d_available(folder: str | os.PathLike | None = None) -> bool:
    """Whether Sweet Home 3D libraries (*.sh3f) are installed."""
    d = _sh3d_dir(folder)
    return d.is_dir() and any(d.glob("*.sh3f"))


def _read_properties(text: str) -> dict[str, str]:
    """Java .properties: comments (#, !), `key=value` or `key: value`, backslash line
    continuations and \\uXXXX escapes."""
    out: dict[str, str] = {}
    lines = iter(text.splitlines())
    for line in lines:
        line = line.lstrip()
        if not line or line[0] in "#!":
            continue
        while line.endswith("\\") and (len(line) - len(line.rstrip("\\"))) % 2 == 1:
            line = line[:-1] + next(lines, "").lstrip()
        m = re.match(r"((?:\\.|[^=:\s])+)\s*[=:\s]\s*(.*)$", line)
        if m:
            key, value = (re.sub(r"\\u([0-9a-fA-F]{4})", lambda g: chr(int(g[1], 16)), s)
                          .replace("\\", "") for s in m.groups())
            out[key] = value
    return out


@lru_cache(maxsize=4)
def _catalog(folder: str) -> tuple[SH3DEntry, ...]:
    entries = []
    for lib in sorted(Path(folder).glob("*.sh3f")):
        with zipfile.ZipFile(lib) as zf:
            props = _read_properties(zf.read("PluginFurnitureCatalog.properties").decode("latin-1"))
        for key in props:
            if not key.startswith("id#"):
                continue
            n = key[3:]
            try:
                rot = props.get(f"modelRotation#{n}")
                entries.append(SH3DEntry(
                    library=str(lib), id=props[key], name=props.get(f"name#{n}", ""),
                    category=props.get(f"category#{n}", ""),
                    model=props[f"model#{n}"].lstrip("/"), width=float(props[f"width#{n}"]),
                    depth=float(props[f"depth#{n}"]), height=float(props[f"height#{n}"]),
                    rotation=tuple(float(v) for v in rot.split()) if rot else None))
            except (KeyError, ValueError):
                continue  # an entry without a model or size cannot be placed
    return tuple(entries)


def sweethome3d_catalog(folder: str | os.PathLike | None = None, name: str | None = None,
                        category: str | None = None) -> list[SH3DEntry]:
    """Catalog entries of the installed libraries, optionally filtered by a case-insensitive
    substring of the name and by category. Raises ModelNotAvailable when none are installed."""
    d = _sh3d_dir(folder)
    if not sweethome3d_available(d):
        raise ModelNotAvailable(f"no Sweet Home 3D furniture libraries (*.sh3f) in {d}: install "
                                f"Debian's package with `apt-get install sweethome3d-furniture`")
    out = list(_catalog(str(d)))
    if name:
        out = [e for e in out if name.lower() in e.name.lower()]
    if category:
        out = [e for e in out if e.category.lower() == category.lower()]
    return out


@lru_cache(maxsize=32)
def _sweethome3d(entry: SH3DEntry) -> trimesh.Trimesh:
    with zipfile.ZipFile(entry.library) as zf:
        base = entry.model.rsplit("/", 1)[0] + "/" if "/" in entry.model else ""
        files = {n[len(base):]: zf.read(n) for n in zf.namelist()
                 if n.startswith(base) and not n.endswith("/")}
    obj = files[entry.model[len(base):]]
    loaded = trimesh.load(io.BytesIO(obj), file_type="obj", process=False,
                          resolver=trimesh.resolvers.ZipResolver(files))
    mesh = to_colored_mesh(loaded)
    if entry.rotation:
        rot = np.eye(4)
        rot[:3, :3] = np.reshape(entry.rotation, (3, 3))
        mesh.apply_transform(rot)
    # Sweet Home 3D stretches a model to its catalog size: width x, height y, depth z (cm)
    size = mesh.extents
    target = np.array([entry.width, entry.height, entry.depth]) / 100.0
    mesh.apply_scale(np.where(size > 1e-9, target / np.maximum(size, 1e-9), 1.0))
    label = _sh3d_label(entry)
    return _finish(normalize(mesh, up="y"), entry.source, label)


def _sh3d_label(entry: SH3DEntry) -> str:
    """A furniture label from the catalog name's head noun (`scenes.labels.furniture_kind`:
    "Corner sofa" -> "sofa", "Bedside table" -> "night stand"), else the name ("Toilet brush"
    stays "toilet brush", not a toilet)."""
    return furniture_kind(entry.name) or entry.name.lower().strip() or "object"


def load_sweethome3d(entry: SH3DEntry | str,
                     folder: str | os.PathLike | None = None) -> trimesh.Trimesh:
    """A Sweet Home 3D model (an entry or its catalog id), scaled to the catalog size, in the
    furniture frame. Cached; returns a copy."""
    if isinstance(entry, str):
        found = [e for e in sweethome3d_catalog(folder) if e.id == entry]
        if not found:
            raise KeyError(f"no Sweet Home 3D catalog entry with id {entry!r}")
        entry = found[0]
    return _sweethome3d(entry).copy()


# -- one name space -------------------------------------------------------------------------------
def list_models(root: str | os.PathLike | None = None) -> list[str]:
    """Names of every model available here: "polyhaven:<name>" and, when installed,
    "sh3d:<id>"."""
    names = [f"polyhaven:{n}" for n in polyhaven_models(root)]
    if sweethome3d_available():
        names += [e.source for e in sweethome3d_catalog()]
    return names


def load_model(name: str, root: str | os.PathLike | None = None) -> trimesh.Trimesh:
    """A model by source name ("polyhaven:sofa_03" or "sh3d:<id>"; a bare name is Poly Haven)."""
    source, _, key = name.partition(":") if ":" in name else ("polyhaven", "", name)
    if source == "polyhaven":
        return load_polyhaven(key, root)
    if source == "sh3d":
        return load_sweethome3d(key)
    raise KeyError(f"unknown model source {source!r} in {name!r}; use 'polyhaven:' or 'sh3d:'")
