"""ScanNet scenes: read and write the real file layout.

A scene folder `<id>/` holds (names as ScanNet v2 ships them):
- `<id>_vh_clean_2.ply`: binary little-endian PLY; vertex `x y z` (float) `red green blue alpha`
  (uchar); face `vertex_indices` (list uchar int).
- `<id>_vh_clean_2.labels.ply`: the same plus vertex `label` (ushort) = NYU40 id (0 none); its
  colours show the labels, not the scan.
- `<id>.aggregation.json`: `{sceneId, appId, segGroups: [{id, objectId, segments, label}],
  segmentsFile}`; `label` is the raw category.
- `<id>_vh_clean_2.0.010000.segs.json`: `{params, sceneId, segIndices}`, one segment id per vertex.
- `scannetv2-labels.combined.tsv` (optional, in the folder or its parent): `raw_category` ->
  `nyu40id`.

Instances come from the segment groups (vertex -> segment -> group). A face belongs to the group
that holds at least two of its three vertices (`face_rule="majority"`, default: boundary faces
between segments are kept) or all three (`face_rule="all"`). A segment claimed by two groups goes
to the first.

Normalisation (`normalize=True`) is HUMANISE's (dataset/align_motion.py): the scene is translated
by minus the mean of its floor vertices, all three coordinates, where floor vertices are those
whose NYU40 label is floor (2) or floor mat (20), from `labels.ply` when present, else from the
aggregation. The floor's mean height is then z = 0 and its xy centroid the origin. HUMANISE uses
no translation for a scene without floor; here that is `NoFloorError`, or with `no_floor="min_z"`
a warning and a translation by minus the xy mean of all vertices and minus the lowest z. The
translation is kept in `scene.meta["scannet"]["translation"]` (HUMANISE's `scene_translation`).
ScanNet's `axisAlignment` (from `<id>.txt`) is applied first only with `axis_align=True`
(HUMANISE does not apply it).
"""

from __future__ import annotations

import colorsys
import csv
import json
import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from msq_hsi.atomic import write_atomic
from scenes.labels import NYU40_NAMES, guess_nyu40
from scenes.mesh_io import NonFiniteVertexError, PointCloudError, check_vertices
from scenes.ply import read_ply, write_ply
from scenes.scene import Instance, Scene, SceneError

FLOOR_IDS = (2, 20)  # NYU40 floor, floor mat (HUMANISE's floor set)
TSV_NAME = "scannetv2-labels.combined.tsv"
TSV_COLUMNS = ("id", "raw_category", "category", "count", "nyu40id", "eigen13id", "nyuClass",
               "nyu40class", "eigen13class", "ModelNet40", "ModelNet10", "ShapeNetCore55",
               "synsetoffset", "wnsynsetid", "wnsynsetkey", "mpcat40", "mpcat40index")
SEG_PARAMS = {"kThresh": "0.0001", "segMinVerts": "20", "minPoints": "750", "maxPoints": "30000",
              "thinThresh": "0.05", "flatThresh": "0.001", "minLength": "0.02", "maxLength": "1"}
MESH_PROPS = [("x", "f4"), ("y", "f4"), ("z", "f4"),
              ("red", "u1"), ("green", "u1"), ("blue", "u1"), ("alpha", "u1")]
_PLY_RE = re.compile(r"^(?P<id>.+)_vh_clean_2(\.labels)?\.ply$")

__all__ = ["MissingSegmentsError", "NoFloorError", "is_scannet", "load_scannet",
           "scannet_files", "write_scannet", "NonFiniteVertexError", "PointCloudError"]


class MissingSegmentsError(SceneError):
    """An aggregation group names segment ids that the segs file does not have."""


class NoFloorError(SceneError):
    """Normalisation needs floor vertices (NYU40 floor / floor mat) and the scene has none."""


def scannet_files(path: str | os.PathLike) -> dict[str, Any]:
    """The files of the ScanNet scene at `path` (its folder, or its `_vh_clean_2[.labels].ply`):
    a dict with `scene_id`, `folder` and Paths (or None) `mesh`, `labels`, `aggregation`,
    `segs`, `tsv`, `txt`."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"ScanNet scene not found: {path}")
    if path.is_dir():
        folder, scene_id = path, path.name
        if not (folder / f"{scene_id}_vh_clean_2.ply").exists() and not (
                folder / f"{scene_id}_vh_clean_2.labels.ply").exists():
            found = sorted(folder.glob("*_vh_clean_2*.ply"))
            if not found:
                raise FileNotFoundError(f"{folder}: no <scene>_vh_clean_2.ply in this folder")
            scene_id = _PLY_RE.match(found[0].name)["id"]  # type: ignore[index]
    else:
        match = _PLY_RE.match(path.name)
        if match is None:
            raise SceneError(f"{path}: not a ScanNet mesh (<scene>_vh_clean_2[.labels].ply)")
        folder, scene_id = path.parent, match["id"]

    def first(*names: str) -> Path | None:
        return next((folder / n for n in names if (folder / n).is_file()), None)

    files: dict[str, Any] = {
        "scene_id": scene_id, "folder": folder,
        "mesh": first(f"{scene_id}_vh_clean_2.ply"),
        "labels": first(f"{scene_id}_vh_clean_2.labels.ply"),
        "aggregation": first(f"{scene_id}.aggregation.json",
                             f"{scene_id}_vh_clean.aggregation.json"),
        "segs": first(f"{scene_id}_vh_clean_2.0.010000.segs.json"),
        "txt": first(f"{scene_id}.txt"),
    }
    files["tsv"] = next((p for p in (folder / TSV_NAME, folder.parent / TSV_NAME) if p.is_file()),
                        None)
    return files


def is_scannet(path: str | os.PathLike) -> bool:
    """True for a ScanNet scene folder or a `<scene>_vh_clean_2[.labels].ply` file."""
    path = Path(path)
    if path.is_dir():
        return any(path.glob("*_vh_clean_2*.ply"))
    return _PLY_RE.match(path.name) is not None


def load_scannet(path: str | os.PathLike, *, normalize: bool = True, no_floor: str = "error",
                 face_rule: str = "majority", axis_align: bool = False,
                 label_map: str | os.PathLike | None = None) -> Scene:
    """Read a ScanNet scene (see the module docstring for the files and the rules).

    `label_map`: a `scannetv2-labels.combined.tsv` (default: found beside the scene). Instance
    NYU40 ids come from the majority `labels.ply` label of the instance's vertices, else the tsv,
    else `scenes.loaders.guess_nyu40` of the raw label."""
    if face_rule not in ("majority", "all"):
        raise ValueError(f"face_rule must be 'majority' or 'all', got {face_rule!r}")
    if no_floor not in ("error", "min_z"):
        raise ValueError(f"no_floor must be 'error' or 'min_z', got {no_floor!r}")
    files = scannet_files(path)
    sid = files["scene_id"]
    mesh_path = files["mesh"] or files["labels"]
    ply = read_ply(mesh_path)
    vert = ply.get("vertex", {})
    if not {"x", "y", "z"} <= set(vert):
        raise SceneError(f"{mesh_path}: the PLY has no vertex x, y, z")
    vertices = np.stack([vert["x"], vert["y"], vert["z"]], axis=1).astype(np.float64)
    faces = ply.get("faces")
    if faces is None or len(faces) == 0:
        raise PointCloudError(f"{mesh_path}: a point cloud ({len(vertices)} points, no faces); "
                              f"a ScanNet scene needs the mesh")
    check_vertices(vertices, mesh_path)
    n = len(vertices)
    if faces.min() < 0 or faces.max() >= n:
        raise SceneError(f"{mesh_path}: faces index vertices outside 0..{n - 1}")
    colors = np.full((n, 4), 255, np.uint8)
    for k, c in enumerate(("red", "green", "blue", "alpha")):
        if c in vert:
            colors[:, k] = vert[c]

    vlabel = None
    if files["labels"] is not None:
        lab = ply["vertex"] if files["labels"] == mesh_path else read_ply(files["labels"])["vertex"]
        if "label" not in lab or len(lab["label"]) != n:
            raise SceneError(f"{files['labels']}: needs a vertex 'label' per vertex of {mesh_path}"
                             f" ({n} vertices)")
        vlabel = np.asarray(lab["label"], np.int64)

    groups, vgroup = _read_groups(files, n)
    tsv = _read_tsv(Path(label_map) if label_map is not None else files["tsv"])
    nyu = []
    for g in groups:
        members = vlabel[vgroup == g["index"]] if vlabel is not None else np.zeros(0, np.int64)
        members = members[members > 0]
        if len(members):
            nyu.append(int(np.bincount(members).argmax()))
        else:
            nyu.append(tsv.get(g["label"].strip().lower()) or guess_nyu40(g["label"]))
    if vlabel is None:  # per-vertex NYU40 from the groups, for the floor test
        vlabel = np.where(vgroup >= 0, np.array([0, *nyu])[vgroup + 1], 0)

    align = None
    if axis_align and files["txt"] is not None:
        align = _axis_alignment(files["txt"])
        if align is not None:
            vertices = vertices @ align[:3, :3].T + align[:3, 3]
    translation, mode = np.zeros(3), "none"
    if normalize:
        floor = np.isin(vlabel, FLOOR_IDS)
        if floor.any():
            translation, mode = -vertices[floor].mean(axis=0), "humanise"
        elif no_floor == "min_z":
            warnings.warn(f"ScanNet scene {sid}: no floor vertices (NYU40 floor / floor mat); "
                          f"normalised by the xy mean and the lowest z instead", stacklevel=2)
            translation = -np.array([*vertices[:, :2].mean(0), vertices[:, 2].min()])
            mode = "min_z"
        else:
            raise NoFloorError(f"ScanNet scene {sid}: no floor vertices (NYU40 floor or floor "
                               f"mat) to normalise by; pass normalize=False or no_floor='min_z'")
        translation = translation + 0.0  # no -0.0 in the metadata
        vertices = vertices + translation

    fg = vgroup[faces]  # (F, 3) group index per corner
    if face_rule == "all":
        face_group = np.where((fg[:, 0] == fg[:, 1]) & (fg[:, 1] == fg[:, 2]), fg[:, 0], -1)
    else:
        face_group = np.where((fg[:, 0] == fg[:, 1]) | (fg[:, 0] == fg[:, 2]), fg[:, 0],
                              np.where(fg[:, 1] == fg[:, 2], fg[:, 1], -1))
    order = np.argsort(face_group, kind="stable")
    bounds = np.searchsorted(face_group[order], np.arange(-1, len(groups) + 1))
    instances, empty = [], []
    for g, nyu40 in zip(groups, nyu, strict=True):
        fidx = order[bounds[g["index"] + 1]:bounds[g["index"] + 2]]
        if len(fidx) == 0:
            empty.append(f"{g['id']} ({g['label']})")
            continue
        instances.append(Instance(id=g["id"], label=g["label"], nyu40=nyu40, faces=fidx))
    if empty:
        warnings.warn(f"ScanNet scene {sid}: segment groups without faces skipped: "
                      f"{', '.join(empty)}", stacklevel=2)
    mesh = trimesh.Trimesh(vertices, faces, vertex_colors=colors, process=False)
    meta = {"source": str(mesh_path), "format": "scannet", "scannet": {
        "scene_id": sid, "translation": translation.tolist(), "normalization": mode,
        "face_rule": face_rule, "axis_alignment": None if align is None else align.tolist()}}
    return Scene(mesh, instances, name=sid, meta=meta)


def _read_groups(files: dict[str, Any], n: int) -> tuple[list[dict[str, Any]], np.ndarray]:
    """Segment groups (`index`, `id`, `label`) and the group index per vertex `(n,)` (-1 none)."""
    vgroup = np.full(n, -1, np.int64)
    if files["aggregation"] is None:
        return [], vgroup
    agg = _read_json(files["aggregation"], ("segGroups",))
    segs_path = files["segs"]
    if segs_path is None and agg.get("segmentsFile"):
        named = files["folder"] / str(agg["segmentsFile"]).removeprefix("scannet.")
        segs_path = named if named.is_file() else None
    if segs_path is None:
        raise FileNotFoundError(f"{files['aggregation']}: its segments file "
                                f"{files['scene_id']}_vh_clean_2.0.010000.segs.json is missing")
    seg = np.asarray(_read_json(segs_path, ("segIndices",))["segIndices"], np.int64)
    if len(seg) != n:
        raise SceneError(f"{segs_path}: {len(seg)} segIndices for a mesh of {n} vertices")
    ids, inverse = np.unique(seg, return_inverse=True)
    seg_group = np.full(len(ids), -1, np.int64)
    groups = []
    for k, g in enumerate(agg["segGroups"]):
        label = str(g.get("label", ""))
        gid = int(g.get("objectId", g.get("id", k)))
        wanted = np.asarray(g.get("segments", []), np.int64)
        pos = np.clip(np.searchsorted(ids, wanted), 0, max(len(ids) - 1, 0))
        found = ids[pos] == wanted if len(ids) else np.zeros(len(wanted), bool)
        if not found.all():
            missing = wanted[~found].tolist()
            raise MissingSegmentsError(
                f"{files['aggregation']}: group {gid} ({label!r}) names segments "
                f"{missing[:10]}{' ...' if len(missing) > 10 else ''} that {segs_path.name} "
                f"does not have")
        free = pos[seg_group[pos] < 0]  # a segment claimed twice stays with the first group
        seg_group[free] = len(groups)
        groups.append({"index": len(groups), "id": gid, "label": label})
    vgroup[:] = seg_group[inverse]
    return groups, vgroup


def _read_json(path: Path, keys: tuple[str, ...]) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise SceneError(f"{path}: not valid JSON ({exc})") from exc
    missing = [k for k in keys if not isinstance(data, dict) or k not in data]
    if missing:
        raise SceneError(f"{path}: missing key(s) {missing}")
    return data


def _read_tsv(path: Path | None) -> dict[str, int]:
    """raw_category (lower case) -> nyu40id from a scannetv2-labels.combined.tsv."""
    if path is None:
        return {}
    if not path.is_file():
        raise FileNotFoundError(f"label map not found: {path}")
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    if rows and not {"raw_category", "nyu40id"} <= set(rows[0]):
        raise SceneError(f"{path}: needs the columns raw_category and nyu40id")
    return {r["raw_category"].strip().lower(): int(r["nyu40id"]) for r in rows
            if r.get("nyu40id", "").strip().isdigit()}


def _axis_alignment(path: Path) -> np.ndarray | None:
    for line in path.read_text().splitlines():
        if line.strip().startswith("axisAlignment"):
            values = [float(v) for v in line.split("=", 1)[1].split()]
            if len(values) != 16:
                raise SceneError(f"{path}: axisAlignment needs 16 numbers, got {len(values)}")
            return np.array(values).reshape(4, 4)
    return None


# -- writer ------------------------------------------------------------------------------------
def write_scannet(scene: Scene, folder: str | os.PathLike, scene_id: str = "scene0000_00", *,
                  tsv: bool = True) -> dict[str, Path]:
    """Write `scene` as ScanNet files in `folder` (created): the mesh PLY, the labels PLY, the
    aggregation and segs JSON and (with `tsv`) a label map; each file goes to a temporary name,
    then `os.replace`. Returns the paths by kind (`mesh`, `labels`, `aggregation`, `segs`, `tsv`).

    ScanNet labels vertices, a `Scene` faces: a vertex used by faces of different owners
    (instances or none) is duplicated at the end of the vertex list so each owner keeps its
    faces on reading back; without such vertices the vertices and faces are written unchanged.
    Segments are the connected pieces of each owner (id = its smallest vertex index)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    verts = np.asarray(scene.mesh.vertices, np.float64)
    faces = np.asarray(scene.mesh.faces, np.int64)
    rgba = np.full((len(verts), 4), 255, np.uint8)
    rgba[:, :3] = scene.vertex_colors
    if getattr(scene.mesh.visual, "kind", None) == "vertex":
        rgba[:, 3] = np.asarray(scene.mesh.visual.vertex_colors)[:, 3]
    verts, rgba, faces, owner = _split_shared(verts, rgba, faces, scene.face_instance)
    n = len(verts)

    graph = coo_matrix((np.ones(faces.size), (faces.reshape(-1), np.roll(faces, 1, 1).ravel())),
                       shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    first = np.full(comp.max() + 1, n, np.int64)
    np.minimum.at(first, comp, np.arange(n))
    seg = first[comp]

    nyu = np.zeros(n, np.uint16)
    groups = []
    for inst in scene.instances:
        mine = owner == inst.id
        nyu[mine] = inst.nyu40
        groups.append({"id": inst.id, "objectId": inst.id,
                       "segments": np.unique(seg[mine]).tolist(), "label": inst.label})

    paths = {"mesh": folder / f"{scene_id}_vh_clean_2.ply",
             "labels": folder / f"{scene_id}_vh_clean_2.labels.ply",
             "aggregation": folder / f"{scene_id}.aggregation.json",
             "segs": folder / f"{scene_id}_vh_clean_2.0.010000.segs.json"}
    fields = {"x": verts[:, 0], "y": verts[:, 1], "z": verts[:, 2], "red": rgba[:, 0],
              "green": rgba[:, 1], "blue": rgba[:, 2], "alpha": rgba[:, 3]}
    write_ply(paths["mesh"], MESH_PROPS, fields, faces, comment="VCGLIB generated")
    palette = _palette()[np.minimum(nyu, 40)]
    fields.update(red=palette[:, 0], green=palette[:, 1], blue=palette[:, 2], label=nyu)
    write_ply(paths["labels"], [*MESH_PROPS, ("label", "u2")], fields, faces,
              comment="MLIB generated")
    write_atomic(paths["segs"], json.dumps(
        {"params": SEG_PARAMS, "sceneId": scene_id, "segIndices": seg.tolist()}))
    write_atomic(paths["aggregation"], json.dumps(
        {"sceneId": f"scannet.{scene_id}", "appId": "Aggregator.v2", "segGroups": groups,
         "segmentsFile": f"scannet.{paths['segs'].name}"}, indent=1))
    if tsv:
        paths["tsv"] = folder / TSV_NAME
        rows: dict[str, list[Any]] = {}
        for inst in scene.instances:
            row = rows.setdefault(inst.label, [len(rows) + 1, inst.label, inst.label, 0,
                                               inst.nyu40, "", "", _nyu_name(inst.nyu40)])
            row[3] += 1
        lines = ["\t".join(TSV_COLUMNS)] + [
            "\t".join(str(v) for v in row + [""] * (len(TSV_COLUMNS) - len(row)))
            for row in rows.values()]
        write_atomic(paths["tsv"], "\n".join(lines) + "\n")
    return paths


def _split_shared(verts: np.ndarray, rgba: np.ndarray, faces: np.ndarray,
                  face_owner: np.ndarray) -> tuple[np.ndarray, ...]:
    """Duplicate vertices used by faces of several owners; returns vertices `(V', 3)`, colours
    `(V', 4)`, faces `(F, 3)` and the owner per vertex `(V',)` (-1 none or unused)."""
    corner_v = faces.reshape(-1)
    corner_o = np.repeat(face_owner, 3)
    pairs, inverse = np.unique(np.stack([corner_v, corner_o], 1), axis=0, return_inverse=True)
    # the first pair of each vertex keeps its index; later pairs become new vertices
    keep = np.ones(len(pairs), bool)
    keep[1:] = pairs[1:, 0] != pairs[:-1, 0]
    new_index = np.where(keep, pairs[:, 0], len(verts) + np.cumsum(~keep) - 1)
    extra = pairs[~keep, 0]
    owner = np.full(len(verts) + len(extra), -1, np.int64)
    owner[new_index] = pairs[:, 1]
    return (np.concatenate([verts, verts[extra]]), np.concatenate([rgba, rgba[extra]]),
            new_index[inverse.reshape(-1)].reshape(faces.shape), owner)


def _nyu_name(nyu40: int) -> str:
    return NYU40_NAMES[nyu40 - 1] if 1 <= nyu40 <= 40 else ""


def _palette() -> np.ndarray:
    """`(41, 3)` uint8 colours for NYU40 ids 0..40 (0 black); evenly spread hues, not ScanNet's
    own palette."""
    rgb = [(0.0, 0.0, 0.0)] + [colorsys.hsv_to_rgb((k * 0.618034) % 1, 0.65, 0.9)
                               for k in range(40)]
    return (np.array(rgb) * 255).round().astype(np.uint8)
