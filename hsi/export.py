"""Exporters (`exporter` plugins) for a generated motion, its scene and its scores; `export` runs
several at once. Every file is written atomically (temporary name, then rename).

Frames: `motion.joints` are in the motion's own frame and `transform` (4x4, default identity)
maps them into the scene frame, e.g. `scenes.crop.invert(crop_matrix)` for a motion generated in
a crop. The NPZ keeps the joints as given plus the transform; BVH and GLB are written in the
scene frame (transform applied), so that they line up with the scene in Blender.

- "npz": a Motion NPZ (`joints`, `fps`, `text`, `meta`; `Motion.load` reads it and ignores the
  rest) plus `scene_id` (str) and `transform` (4x4 float64). `read_export_npz` reads all of it.
- "bvh": `msq.io.save_bvh` (SMPL joint names, y-up, centimetres).
- "glb": the scene (`scenes.export.scene_to_glb`, y-up, one node per instance) plus the body,
  written as glTF 2.0 JSON + binary buffer by this module (trimesh cannot write animations).
  `mode="animated"` (default): a node-animated body, the capsule proxy of `hsi.scoring.body_proxy`
  (what is scored is what you see) built from rigid parts under one root node "body" (which carries
  the z-up -> y-up rotation): a sphere node per distinct capsule end point (taken from
  `hsi.scoring.body_proxy.segments`: 20 joints, the 2 hand tips and the 4 ends of the raised foot
  capsules; radius = the largest capsule radius meeting there) with a translation channel, and an
  open cylinder node per bone (unit length along +y) with translation, rotation and scale channels.
  At every frame the union of these parts is the union of the capsules (up to polygon sag). One
  animation "motion", LINEAR interpolation, key times k / fps; the nodes' static TRS is frame 0.
  Blender's glTF importer imports node animation as object animation. The file passes the
  Khronos glTF-Validator (the version and its report: README, "Rendering and export").
  `mode="frames"`: one static `hsi.scoring.body_proxy.body_mesh` node per `every`-th frame
  (default: about 30 bodies, the last frame included), a "ghost trail" for figures.
- "json": the scores as JSON: numbers as floats (NaN/inf -> null), sorted keys, nested dicts and
  lists kept.
"""

from __future__ import annotations

import json
import math
import os
import struct
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from hsi.registry import REGISTRY, register
from hsi.scoring import body_proxy as body
from msq.axes import zup_to_yup
from msq.io import save_bvh
from msq.motion import Motion, MotionError
from msq.skeleton import JOINT_NAMES
from msq_hsi.atomic import atomic_path, write_atomic

FORMATS = ("npz", "bvh", "glb", "json")
SUFFIXES = {"npz": ".npz", "bvh": ".bvh", "glb": ".glb", "json": ".scores.json"}
BODY_RGBA = (0.25, 0.45, 0.85, 1.0)
# the project's z-up -> glTF y-up rotation, (x, y, z) -> (-x, z, y) (msq.axes, scenes.loaders)
ZUP_TO_YUP = zup_to_yup(np.eye(3)).T
_F32, _U32 = 5126, 5125  # glTF component types
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_DTYPES = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32,
           5126: np.float32}


def _transform(transform: Any) -> np.ndarray:
    m = np.eye(4) if transform is None else np.asarray(transform, dtype=np.float64)
    if m.shape != (4, 4) or not np.isfinite(m).all() or not np.allclose(m[3], [0, 0, 0, 1]):
        raise ValueError(f"transform: expected a finite 4x4 affine matrix (last row 0 0 0 1), "
                         f"got {m.tolist() if m.size <= 16 else m.shape}")
    return m


def scene_joints(motion: Motion, transform: Any = None) -> np.ndarray:
    """`motion.joints` `(T, 22, 3)` mapped by `transform` into the scene frame (float64)."""
    m = _transform(transform)
    return np.asarray(motion.joints, np.float64) @ m[:3, :3].T + m[:3, 3]


# -- npz, bvh, json -----------------------------------------------------------------------------
@register("exporter", "npz")
def export_npz(motion: Motion, path: str | os.PathLike, *, scene: Any = None,
               transform: Any = None, scene_id: str | None = None, **_: Any) -> Path:
    """Motion NPZ + `scene_id` + `transform` (module docstring)."""
    path = Path(path)
    if scene_id is None:
        scene_id = getattr(scene, "name", None) or str(motion.meta.get("scene_id", ""))
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, joints=motion.joints.astype(np.float32),
                            fps=np.float64(motion.fps), text=np.str_(motion.text),
                            meta=np.str_(json.dumps(motion.meta)), scene_id=np.str_(scene_id),
                            transform=_transform(transform))
    return path


def read_export_npz(path: str | os.PathLike) -> tuple[Motion, str, np.ndarray]:
    """The `(motion, scene_id, transform)` of an NPZ written by `export_npz` (a plain Motion NPZ
    gives "" and the identity)."""
    motion = Motion.load(path)
    with np.load(path, allow_pickle=False) as data:
        scene_id = str(data["scene_id"]) if "scene_id" in data.files else ""
        transform = data["transform"] if "transform" in data.files else np.eye(4)
    try:
        return motion, scene_id, _transform(transform)
    except ValueError as err:
        raise MotionError(f"{path}: {err}") from None


@register("exporter", "bvh")
def export_bvh(motion: Motion, path: str | os.PathLike, *, transform: Any = None,
               **_: Any) -> Path:
    """The motion in the scene frame as a BVH (`msq.io.save_bvh`)."""
    joints = scene_joints(motion, transform)
    return save_bvh(motion.copy(joints=joints.astype(np.float32)), path)


def _plain(value: Any, where: str) -> Any:
    """`value` as JSON-ready Python: numbers -> float (non-finite -> None), bools and strings
    kept, mappings (str keys) and sequences recursed."""
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, str):
        return value
    if isinstance(value, int | float | np.integer | np.floating):
        return float(value) if math.isfinite(float(value)) else None
    if value is None:
        return None
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, list | tuple):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise TypeError(f"scores{where}: cannot write a {type(value).__name__} to JSON")


@register("exporter", "json")
def export_json(motion: Motion | None, path: str | os.PathLike, *,
                scores: Mapping[str, Any] | None = None, **_: Any) -> Path:
    """`scores` as JSON (floats, sorted keys, indent 2)."""
    if scores is None:
        raise ValueError("the json exporter needs scores=")
    text = json.dumps(_plain(scores, ""), sort_keys=True, indent=2, allow_nan=False)
    return write_atomic(path, text + "\n")


# -- glTF / GLB --------------------------------------------------------------------------------
class _Gltf:
    """A glTF 2.0 document with one binary buffer, started empty or from GLB bytes."""

    def __init__(self, base: bytes | None = None) -> None:
        if base is None:
            self.doc: dict[str, Any] = {"asset": {"version": "2.0"}, "scene": 0,
                                        "scenes": [{"nodes": []}]}
            self.bin = bytearray()
        else:
            self.doc, data = parse_glb(base)
            if len(self.doc.get("buffers", [])) > 1:
                raise ValueError("the scene GLB has several buffers; expected one")
            self.bin = bytearray(data)
            # trimesh leaves bufferView.target unset (the Khronos validator hints about it)
            views = self.doc.get("bufferViews", [])
            for mesh in self.doc.get("meshes", []):
                for prim in mesh["primitives"]:
                    used = [(a, _ARRAY_BUFFER) for a in prim["attributes"].values()]
                    used += [(prim["indices"], _ELEMENT_ARRAY_BUFFER)] if "indices" in prim else []
                    for acc, target in used:
                        views[self.doc["accessors"][acc]["bufferView"]].setdefault("target",
                                                                                  target)
        self.doc["asset"]["generator"] = "msq-hsi hsi.export (+ " + \
            self.doc["asset"].get("generator", "") + ")"

    def add(self, key: str, item: dict[str, Any]) -> int:
        items = self.doc.setdefault(key, [])
        items.append(item)
        return len(items) - 1

    def accessor(self, array: np.ndarray, kind: str, target: int | None = None,
                 bounds: bool = False) -> int:
        array = np.ascontiguousarray(array, np.uint32 if target == _ELEMENT_ARRAY_BUFFER
                                     else np.float32)
        self.bin.extend(b"\0" * (-len(self.bin) % 4))  # every view starts 4-byte aligned
        view = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": array.nbytes}
        if target is not None:
            view["target"] = target
        self.bin.extend(array.tobytes())
        acc = {"bufferView": self.add("bufferViews", view), "byteOffset": 0,
               "componentType": _U32 if array.dtype == np.uint32 else _F32,
               "count": int(array.shape[0]), "type": kind}
        if bounds:
            flat = array.reshape(len(array), -1)
            acc["min"], acc["max"] = flat.min(0).tolist(), flat.max(0).tolist()
        return self.add("accessors", acc)

    def mesh(self, name: str, vertices: np.ndarray, normals: np.ndarray, faces: np.ndarray,
             material: int) -> int:
        prim = {"attributes": {
            "POSITION": self.accessor(vertices, "VEC3", _ARRAY_BUFFER, bounds=True),
            "NORMAL": self.accessor(normals, "VEC3", _ARRAY_BUFFER)},
            "indices": self.accessor(faces.reshape(-1), "SCALAR", _ELEMENT_ARRAY_BUFFER,
                                     bounds=True),
            "material": material, "mode": 4}
        return self.add("meshes", {"name": name, "primitives": [prim]})

    def to_glb(self) -> bytes:
        self.doc["buffers"] = [{"byteLength": len(self.bin)}]
        text = json.dumps(self.doc, separators=(",", ":")).encode()
        text += b" " * (-len(text) % 4)
        data = bytes(self.bin) + b"\0" * (-len(self.bin) % 4)
        total = 12 + 8 + len(text) + 8 + len(data)
        return (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<I4s", len(text), b"JSON")
                + text + struct.pack("<I4s", len(data), b"BIN\0") + data)


def parse_glb(data: bytes) -> tuple[dict[str, Any], bytes]:
    """The JSON document and the binary buffer of GLB bytes (raises ValueError if malformed)."""
    if len(data) < 20 or data[:4] != b"glTF":
        raise ValueError("not a GLB file (no 'glTF' magic)")
    _, version, total = struct.unpack_from("<4sII", data)
    if version != 2 or total != len(data):
        raise ValueError(f"GLB header: version {version}, length {total} for {len(data)} bytes")
    doc, binary, pos = None, b"", 12
    while pos < total:
        length, kind = struct.unpack_from("<I4s", data, pos)
        chunk = data[pos + 8:pos + 8 + length]
        if len(chunk) != length or length % 4:
            raise ValueError(f"GLB chunk {kind!r} at byte {pos}: bad length {length}")
        if kind == b"JSON":
            doc = json.loads(chunk)
        elif kind == b"BIN\0":
            binary = chunk
        pos += 8 + length
    if doc is None:
        raise ValueError("GLB without a JSON chunk")
    declared = doc.get("buffers", [{}])[0].get("byteLength", 0) if doc.get("buffers") else 0
    if declared > len(binary):
        raise ValueError(f"buffer 0 declares {declared} bytes; the BIN chunk has {len(binary)}")
    return doc, binary[:declared]


def accessor_array(doc: dict[str, Any], binary: bytes, index: int) -> np.ndarray:
    """Accessor `index` as an array `(count,)` or `(count, components)`, checking that it lies
    inside its buffer view and the view inside the buffer."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(_DTYPES[acc["componentType"]])
    ncomp, csize = _NCOMP[acc["type"]], dtype.itemsize
    stride = view.get("byteStride", ncomp * csize)
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    span = (acc["count"] - 1) * stride + ncomp * csize
    if (acc.get("byteOffset", 0) + span > view["byteLength"]
            or view.get("byteOffset", 0) + view["byteLength"] > len(binary)):
        raise ValueError(f"accessor {index} ({acc['count']} x {acc['type']}) overruns its view")
    if start % csize:
        raise ValueError(f"accessor {index} is not aligned to its component size")
    raw = np.frombuffer(binary, np.uint8, count=span, offset=start)
    rows = np.lib.stride_tricks.as_strided(raw, (acc["count"], ncomp * csize), (stride, 1))
    out = np.ascontiguousarray(rows).view(dtype)
    return out[:, 0] if ncomp == 1 else out


def _unit_cylinder(radius: float, sections: int = 16) -> tuple[np.ndarray, ...]:
    """Open cylinder of `radius` from y = 0 to y = 1: vertices, radial normals, faces (outward)."""
    theta = np.linspace(0.0, 2 * np.pi, sections, endpoint=False)
    ring = np.stack([np.cos(theta), np.zeros_like(theta), np.sin(theta)], 1)
    verts = np.concatenate([ring * radius, ring * radius + [0.0, 1.0, 0.0]])
    i = np.arange(sections)
    j = (i + 1) % sections
    faces = np.concatenate([np.stack([i, i + sections, j], 1),
                            np.stack([j, i + sections, j + sections], 1)])
    return verts, np.concatenate([ring, ring]), faces


def _bone_rotations(direction: np.ndarray) -> np.ndarray:
    """Unit quaternions `(T, 4)` xyzw turning +y onto unit `direction` `(T, 3)` (shortest arc),
    kept in one hemisphere from frame to frame so that LINEAR interpolation takes the short way."""
    w = 1.0 + direction[:, 1]
    q = np.stack([direction[:, 2], np.zeros(len(w)), -direction[:, 0], w], 1)
    q[w < 1e-8] = [1.0, 0.0, 0.0, 0.0]  # pointing straight down: half a turn about x
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    flips = np.sign(np.einsum("ij,ij->i", q[1:], q[:-1]))
    flips[flips == 0] = 1.0
    q[1:] *= np.cumprod(flips)[:, None]
    return q


def _add_animated_body(g: _Gltf, joints: np.ndarray, fps: float, material: int) -> list[int]:
    """Sphere + cylinder nodes for every frame of `joints` `(T, 22, 3)` (scene frame, z-up) and
    the animation that moves them; returns the node ids."""
    start, end = body.segments(joints)  # (T, K, 3)
    # the capsules' distinct end points, taken from the proxy itself (so hand tips, raised feet
    # or any later change of hsi.scoring.body_proxy carry over); one that follows a joint is named
    # after it
    points: list[np.ndarray] = []
    names: list[str] = []

    def point_id(traj: np.ndarray, fallback: str) -> int:
        for i, known in enumerate(points):
            if np.allclose(traj, known, rtol=0.0, atol=1e-7):
                return i
        joint = [j for j in range(joints.shape[1])
                 if np.allclose(traj, joints[:, j], rtol=0.0, atol=1e-7)]
        points.append(traj)
        names.append(JOINT_NAMES[joint[0]] if joint else fallback)
        return len(points) - 1

    ends = [(point_id(start[:, k], f"{cap.name}_start"), point_id(end[:, k], f"{cap.name}_end"))
            for k, cap in enumerate(body.CAPSULES)]
    radius = np.zeros(len(points))
    for (a, b), r in zip(ends, body.RADII, strict=True):
        radius[[a, b]] = np.maximum(radius[[a, b]], r)
    meshes: dict[tuple[str, float], int] = {}

    def mesh_for(kind: str, r: float) -> int:
        if (kind, r) not in meshes:
            if kind == "sphere":
                s = trimesh.creation.icosphere(subdivisions=2, radius=r)
                v, n, f = s.vertices, s.vertices / r, s.faces
            else:
                v, n, f = _unit_cylinder(r)
            meshes[kind, r] = g.mesh(f"body_{kind}_{r * 1000:.0f}mm", v, n, f, material)
        return meshes[kind, r]

    times = np.arange(len(joints), dtype=np.float64) / fps
    anim: dict[str, Any] = {"name": "motion", "samplers": [], "channels": []}
    t_acc = g.accessor(times, "SCALAR", bounds=True)

    def channel(node: int, path: str, values: np.ndarray) -> None:
        out = g.accessor(values, "VEC4" if path == "rotation" else "VEC3")
        anim["samplers"].append({"input": t_acc, "output": out, "interpolation": "LINEAR"})
        anim["channels"].append({"sampler": len(anim["samplers"]) - 1,
                                 "target": {"node": node, "path": path}})

    nodes = []
    for p, (name, traj) in enumerate(zip(names, points, strict=True)):
        node = g.add("nodes", {"name": f"body.{name}", "mesh": mesh_for("sphere", radius[p]),
                               "translation": traj[0].tolist()})
        channel(node, "translation", traj)
        nodes.append(node)
    for k, cap in enumerate(body.CAPSULES):
        if ends[k][0] == ends[k][1]:
            continue  # a sphere (the head): its end point node draws it
        bone = end[:, k] - start[:, k]
        length = np.linalg.norm(bone, axis=1)
        safe = np.maximum(length, 1e-6)
        direction = np.where(length[:, None] > 1e-9, bone / safe[:, None], [0.0, 1.0, 0.0])
        rot = _bone_rotations(direction)
        scale = np.stack([np.ones_like(safe), safe, np.ones_like(safe)], 1)
        node = g.add("nodes", {"name": f"body.bone.{cap.name}",
                               "mesh": mesh_for("cylinder", float(body.RADII[k])),
                               "translation": start[0, k].tolist(), "rotation": rot[0].tolist(),
                               "scale": scale[0].tolist()})
        channel(node, "translation", start[:, k])
        channel(node, "rotation", rot)
        channel(node, "scale", scale)
        nodes.append(node)
    g.add("animations", anim)
    return nodes


def _add_frame_bodies(g: _Gltf, joints: np.ndarray, every: int, material: int) -> list[int]:
    """One static `body.body_mesh` node per `every`-th frame (the last frame always included)."""
    frames = sorted({*range(0, len(joints), every), len(joints) - 1})
    nodes = []
    for t in frames:
        m = body.body_mesh(joints[t])
        mesh = g.mesh(f"body.frame_{t:06d}", m.vertices, m.vertex_normals, m.faces, material)
        nodes.append(g.add("nodes", {"name": f"body.frame_{t:06d}", "mesh": mesh}))
    return nodes


def motion_to_glb(motion: Motion, scene: Any = None, *, transform: Any = None,
                  mode: str = "animated", every: int | None = None) -> bytes:
    """GLB bytes of `scene` (if any) plus the body of `motion` (module docstring)."""
    if mode not in ("animated", "frames"):
        raise ValueError(f"glb mode must be 'animated' or 'frames', got {mode!r}")
    joints = scene_joints(motion, transform)
    base = None
    if scene is not None:
        from scenes.export import scene_to_glb

        base = scene_to_glb(scene, y_up=True)
    g = _Gltf(base)
    material = g.add("materials", {"name": "body", "doubleSided": False, "pbrMetallicRoughness": {
        "baseColorFactor": list(BODY_RGBA), "metallicFactor": 0.0, "roughnessFactor": 0.6}})
    if mode == "animated":
        children = _add_animated_body(g, joints, motion.fps, material)
    else:
        every = every or max(1, math.ceil(len(joints) / 30))
        if int(every) < 1:
            raise ValueError(f"glb every must be a positive number of frames, got {every}")
        children = _add_frame_bodies(g, joints, int(every), material)
    quat = Rotation.from_matrix(ZUP_TO_YUP).as_quat()  # xyzw
    root = g.add("nodes", {"name": "body", "rotation": quat.tolist(), "children": children,
                           "extras": {"msq_hsi": {"fps": motion.fps, "frames": len(joints),
                                                  "text": motion.text, "mode": mode,
                                                  "up": "z (this node turns it to y)"}}})
    g.doc["scenes"][g.doc.get("scene", 0)]["nodes"].append(root)
    return g.to_glb()


@register("exporter", "glb")
def export_glb(motion: Motion, path: str | os.PathLike, *, scene: Any = None,
               transform: Any = None, mode: str = "animated", every: int | None = None,
               **_: Any) -> Path:
    """The scene plus the body as a GLB (`motion_to_glb`)."""
    data = motion_to_glb(motion, scene, transform=transform, mode=mode, every=every)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


# -- all at once -------------------------------------------------------------------------------
def export(motion: Motion, scene: Any = None, out_dir: str | os.PathLike | None = None, *,
           formats: Iterable[str] = FORMATS, scores: Mapping[str, Any] | None = None,
           transform: Any = None, name: str = "motion", scene_id: str | None = None,
           options: Mapping[str, Mapping[str, Any]] | None = None) -> dict[str, Path]:
    """Write `motion` (and `scene`, `scores`) in each of `formats` into `out_dir` as
    `<name><suffix>` (suffixes in `SUFFIXES`; a third-party exporter's is `.<format>`, or its
    `suffix` attribute); returns {format: path}. "json" is skipped when `scores` is None.
    `options[format]` are extra keyword arguments for that exporter (e.g. {"glb": {"mode":
    "frames"}}). Formats and the transform are checked before anything is written; each file is
    atomic, but a failure in a later format leaves the earlier files in place."""
    if out_dir is None:
        raise TypeError("export() needs out_dir")
    if not isinstance(motion, Motion):
        raise TypeError(f"export() needs a msq.motion.Motion, got {type(motion).__name__}")
    _transform(transform)
    formats = [formats] if isinstance(formats, str) else formats
    formats = [f for f in dict.fromkeys(formats) if not (f == "json" and scores is None)]
    writers = {f: REGISTRY.get("exporter", f) for f in formats}
    out: dict[str, Path] = {}
    for fmt, writer in writers.items():
        suffix = SUFFIXES.get(fmt) or getattr(writer, "suffix", f".{fmt}")
        out[fmt] = Path(writer(motion, Path(out_dir) / f"{name}{suffix}", scene=scene,
                               scores=scores, transform=transform, scene_id=scene_id,
                               **dict((options or {}).get(fmt, {}))))
    return out
