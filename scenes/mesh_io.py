"""Mesh files as scenes: `load_mesh` reads any mesh file trimesh reads (PLY, OBJ, GLB/glTF, STL,
OFF) into a `Scene` with labelled instances, and the reading pieces it shares with
`scenes.models.load_mesh_file` (one furniture model): `open_mesh_file` (referenced files that
are missing warn with `MissingTextureWarning`), `mesh_parts` (node transforms applied, textures
sampled to vertex colours by `vertex_colours`), `join_parts`, and `apply_frame` (units and up
axis as `scenes.mesh_frame.resolve_frame` decides them).

Errors: `FileNotFoundError` naming the file, `PointCloudError` (points but no faces),
`EmptySceneError` (no triangle), `NonFiniteVertexError` (NaN / inf vertex), all but the first
`SceneError`s. Which loader reads which source is `scenes.loaders`' business, one floor up.
"""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import trimesh

from scenes.labels import clean_label, guess_nyu40
from scenes.mesh_frame import MeshFrame, kinds_for, report_frame, resolve_frame
from scenes.scene import Instance, Scene, SceneError

MESH_SUFFIXES = (".ply", ".obj", ".glb", ".gltf", ".stl", ".off")
# glTF (and Sweet Home 3D) is y-up with the asset's front towards +z. The proper rotation
# (x, y, z) -> (-x, z, y) takes up to +z and that front to +y, the project's facing convention
# (msq.axes uses the same map for motion, so scenes and motions exported together agree).
Y_UP_TO_Z_UP = np.array([[-1.0, 0, 0, 0], [0, 0, 1, 0], [0, 1, 0, 0], [0, 0, 0, 1]])
GREY = (160, 160, 160, 255)


class UnknownFormatError(SceneError):
    """A path whose format no loader reads (the message lists the supported ones)."""


class PointCloudError(SceneError):
    """A file with points but no faces: scenes need a mesh."""


class EmptySceneError(SceneError):
    """A file without any triangle."""


class NonFiniteVertexError(SceneError):
    """A vertex coordinate that is NaN or infinite."""


class MissingTextureWarning(UserWarning):
    """Texture or material files a model references but that are absent (the model loads
    without them). `scenes.models.MissingTextureWarning` is this class."""


def load_mesh(path: str | os.PathLike, up: str = "auto", label: str | None = None, *,
              units: str | float = "auto", split: bool | None = None,
              ground: bool = True) -> Scene:
    """A mesh file as a `Scene` with labelled instances, z-up in metres.

    - `up`: the file's up axis, "y" (rotated to z-up), "z" or "auto"; `units`: "m", "cm", "mm",
      "in", a number (metres per file unit, unchecked) or "auto". glTF is metres and y-up; for
      the rest "auto" decides from plausible sizes and the geometry (`scenes.mesh_frame`),
      with one `FrameGuessWarning` per file saying what it chose and why; an implausible size
      is `ImplausibleSizeError`. A file whose name names furniture must have a furniture size,
      any other may also be a room or a whole scan.
    - Instances: `split=False` makes the whole file one instance labelled `label` (default: the
      file stem without a Poly Haven resolution suffix such as "_1k"). `split=True` makes one
      instance per geometry node, labelled by the node name. `split=None` (default): OBJ, PLY,
      STL and OFF files are one object (their groups are material parts); a glTF scene gets
      one instance per top-level node, where a node named `<other>_<part>` after another
      top-level node `<other>` is a part of it (a cabinet's doors and drawers), and a file that
      comes out as one object is labelled as with `split=False`.
    - `ground`: translate so the lowest vertex is at z = 0 (the floor).
    Vertex colours are kept; textures become vertex colours (`visual.to_color()`), else grey.
    Missing texture files give one `MissingTextureWarning` naming them. `meta["frame"]` holds
    the units and up axis chosen and why (`MeshFrame.to_dict`)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise UnknownFormatError(f"{path}: unknown mesh format {suffix!r}; supported: "
                                 f"{', '.join(MESH_SUFFIXES)}")
    is_gltf = suffix in (".gltf", ".glb")
    kwargs = {"split_object": True, "group_material": False} if suffix == ".obj" and split else {}
    loaded, missing = open_mesh_file(path, **kwargs)
    parts, points = mesh_parts(loaded)
    if not parts:
        if points:
            raise PointCloudError(f"{path}: a point cloud ({points} points, no faces); "
                                  f"a mesh is needed")
        raise EmptySceneError(f"{path}: no triangles in the file (an empty scene)")

    if split:
        key = [p.name for p in parts]
    elif split is None and is_gltf:
        key = _merge_parts([p.top for p in parts])
    else:
        key = [""] * len(parts)
    names = list(dict.fromkeys(key))
    vertices, faces, colours = join_parts(parts)
    check_vertices(vertices, path)
    one = label or clean_label(path.stem)
    frame = resolve_frame(vertices, faces, path, units=units, up=up, label=one,
                          kinds=kinds_for(one if len(names) == 1 else None))
    report_frame(frame, path)
    vertices = apply_frame(vertices, frame)
    shift = np.array([0.0, 0.0, -vertices[:, 2].min() if ground else 0.0])
    vertices = vertices + shift

    face_code = np.repeat([names.index(k) for k in key], [len(p.faces) for p in parts])
    instances = []
    for k, name in enumerate(names):
        text = one if len(names) == 1 else clean_label(name)
        instances.append(Instance(id=k, label=text, nyu40=guess_nyu40(text),
                                  faces=np.flatnonzero(face_code == k)))
    mesh = trimesh.Trimesh(vertices, faces, vertex_colors=colours, process=False)
    meta = {"source": str(path), "format": suffix.lstrip("."), "up": frame.up,
            "units": frame.units, "frame": frame.to_dict(), "translation": shift.tolist(),
            "missing_textures": missing}
    return Scene(mesh, instances, name=clean_label(path.stem), meta=meta)


def apply_frame(vertices: np.ndarray, frame: MeshFrame) -> np.ndarray:
    """File coordinates `(V, 3)` -> z-up metres: y-up files turned by `Y_UP_TO_Z_UP` (a proper
    rotation, so face winding is kept), then scaled by `frame.scale`."""
    out = np.asarray(vertices, np.float64)
    if frame.up == "y":
        out = out @ Y_UP_TO_Z_UP[:3, :3].T
    return out * frame.scale


# -- reading mesh files (shared with scenes.models.load_mesh_file) -----------------------------
class MeshPart(NamedTuple):
    """One geometry node of a loaded file: its top-level node's name, its own name (the
    top-level name instead when it is named after it: a part), vertices `(V, 3)` in the file's
    frame (node transform applied), faces `(F, 3)`, RGBA `(V, 4)`."""

    top: str
    name: str
    vertices: np.ndarray
    faces: np.ndarray
    colours: np.ndarray


def open_mesh_file(path: str | os.PathLike, **kwargs: Any) -> tuple[trimesh.Scene, list[str]]:
    """`trimesh.load_scene(path, process=False, **kwargs)` and the names of the files it
    references but lacks. A missing buffer (nothing loads) is `FileNotFoundError` naming it,
    another parser failure a `SceneError`; missing textures or materials give one
    `MissingTextureWarning` (attributed to the caller's caller: the public loader's caller)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    resolver = _RecordingResolver(path)
    try:
        loaded = trimesh.load_scene(str(path), resolver=resolver, process=False, **kwargs)
    except Exception as exc:  # any parser failure: name the file (and a missing buffer)
        if resolver.missing:
            raise FileNotFoundError(f"{path}: referenced file(s) missing: "
                                    f"{', '.join(resolver.missing)}") from exc
        raise SceneError(f"{path}: could not be read as {path.suffix.lower()} ({exc})") from exc
    if resolver.missing:
        warnings.warn(f"{path.name}: missing texture or material file(s) "
                      f"{', '.join(resolver.missing)}; loaded without them",
                      MissingTextureWarning, stacklevel=3)
    return loaded, resolver.missing


def mesh_parts(loaded: trimesh.Scene) -> tuple[list[MeshPart], int]:
    """The triangle meshes of a loaded scene, one `MeshPart` per geometry node in graph order,
    and the number of vertices of geometry without faces (point clouds, paths)."""
    graph = loaded.graph
    parents = graph.transforms.parents
    parts, points = [], 0
    for node in graph.nodes_geometry:
        transform, geom_name = graph[node]
        geom = loaded.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            points += len(getattr(geom, "vertices", ()))
            continue
        top = node
        while parents.get(top, graph.base_frame) != graph.base_frame:
            top = parents[top]
        part_name = node if node == top or not node.startswith(top) else top
        verts = trimesh.transform_points(np.asarray(geom.vertices, np.float64), transform)
        faces = np.asarray(geom.faces, np.int64)
        if trimesh.transformations.flips_winding(transform):  # a mirroring node: keep normals out
            faces = np.fliplr(faces)
        parts.append(MeshPart(top, part_name, verts, faces, vertex_colours(geom)))
    return parts, points


def join_parts(parts: list[MeshPart]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices `(V, 3)`, faces `(F, 3)` (re-indexed) and colours `(V, 4)` of all parts."""
    offsets = np.cumsum([0] + [len(p.vertices) for p in parts])
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets, strict=False)])
    return (np.concatenate([p.vertices for p in parts]), faces,
            np.concatenate([p.colours for p in parts]))


def vertex_colours(geom: trimesh.Trimesh, default: tuple[int, ...] = GREY) -> np.ndarray:
    """`(V, 4)` uint8 vertex colours of a trimesh geometry: vertex or face colours, a texture
    sampled at the UVs (or its material colour), else `default` (RGB or RGBA) everywhere."""
    visual = geom.visual
    try:
        if getattr(visual, "kind", None) == "texture":
            visual = visual.to_color()
        if getattr(visual, "kind", None) in ("vertex", "face"):
            rgba = np.asarray(visual.vertex_colors, np.uint8)
            if rgba.shape == (len(geom.vertices), 4):
                return rgba
    except Exception:  # texture without UVs or an unreadable image: the default, as documented
        pass
    rgba = (*default, 255)[:4]
    return np.tile(np.array(rgba, np.uint8), (len(geom.vertices), 1))


class _RecordingResolver(trimesh.resolvers.FilePathResolver):
    """Resolves files beside the model and remembers the names it could not find."""

    def __init__(self, source: Path) -> None:
        super().__init__(str(source))
        self.missing: list[str] = []

    def get(self, name: str) -> bytes:
        try:
            return super().get(name)
        except FileNotFoundError:
            if name not in self.missing:
                self.missing.append(name)
            raise


def _merge_parts(names: list[str]) -> list[str]:
    """Map each top-level node name to its object: `cab_door_01` -> `cab` when `cab` exists."""
    unique = set(names)

    def root(name: str) -> str:
        owners = [o for o in unique if o != name and re.match(re.escape(o) + r"[_\- ]", name)]
        return min(owners, key=len) if owners else name

    return [root(n) for n in names]


def check_vertices(vertices: np.ndarray, source: Any) -> None:
    """Raise `NonFiniteVertexError` naming the first vertex `(V, 3)` that is NaN or infinite."""
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise NonFiniteVertexError(f"{source}: vertex {k} is not finite ({vertices[k].tolist()});"
                                   f" {int(bad.sum())} such vertices")
