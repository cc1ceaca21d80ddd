"""A fast PLY reader and writer for ScanNet-size meshes (binary little/big endian or ASCII in,
binary little-endian out); `scenes.scannet` reads and writes its files with them."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from msq_hsi.atomic import atomic_open
from scenes.scene import SceneError

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
              "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
              "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
              "float64": "f8"}
_PLY_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
              "u4": "uint", "f4": "float", "f8": "double"}


def read_ply(path: str | os.PathLike) -> dict[str, Any]:
    """Elements of a PLY file (binary little/big endian or ASCII) as `{element: {property:
    array}}`, plus `faces`: `(F, 3)` int64 triangles (polygons fanned) or None.

    Vectorised: an element of scalars is one `np.frombuffer` with a structured dtype; a list
    element whose lists all have the first record's length (ScanNet's triangles) is one too;
    mixed list lengths fall back to a per-record loop."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"PLY file not found: {path}")
    data = path.read_bytes()
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise SceneError(f"{path}: not a PLY file (no 'ply' ... 'end_header' header)")
    offset = data.index(b"\n", end) + 1
    fmt, elements = None, []
    for line in data[:end].decode("ascii", "replace").splitlines()[1:]:
        word = line.split()
        if not word or word[0] in ("comment", "obj_info"):
            continue
        try:
            if word[0] == "format":
                fmt = word[1]
            elif word[0] == "element":
                elements.append((word[1], int(word[2]), []))
            elif word[0] == "property" and word[1] == "list":
                elements[-1][2].append((word[4], _PLY_TYPES[word[3]], _PLY_TYPES[word[2]]))
            elif word[0] == "property":
                elements[-1][2].append((word[2], _PLY_TYPES[word[1]], None))
        except (IndexError, KeyError, ValueError) as exc:
            raise SceneError(f"{path}: bad PLY header line {line!r}") from exc
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise SceneError(f"{path}: unsupported PLY format {fmt!r}")
    out: dict[str, Any] = {}
    tokens = data[offset:].split() if fmt == "ascii" else None
    endian = ">" if fmt == "binary_big_endian" else "<"
    pos = 0 if tokens is not None else offset  # token index (ASCII) or byte offset
    for name, count, props in elements:
        try:
            if tokens is not None:
                out[name], pos = _ascii_element(tokens, pos, count, props)
            else:
                out[name], pos = _binary_element(data, pos, count, props, endian)
        except (ValueError, IndexError) as exc:
            raise SceneError(f"{path}: element {name!r} is truncated or malformed") from exc
    face = out.get("face", {})
    lists = [v for k, v in face.items() if k in ("vertex_indices", "vertex_index")]
    out["faces"] = _fan(lists[0]) if lists else None
    return out


def _binary_element(buf: bytes, offset: int, count: int, props: list, e: str) -> tuple[dict, int]:
    sizes, pos = [], offset  # list lengths of the first record
    for _, typ, ctyp in props:
        if ctyp is None:
            pos += np.dtype(typ).itemsize
        else:
            k = int(np.frombuffer(buf, e + ctyp, 1, pos)[0]) if count else 0
            sizes.append(k)
            pos += np.dtype(ctyp).itemsize + k * np.dtype(typ).itemsize
    fields, it = [], iter(sizes)
    for name, typ, ctyp in props:
        if ctyp is not None:
            fields.append((f"{name}__n", e + ctyp))
        fields.append((name, e + typ, (next(it),)) if ctyp is not None else (name, e + typ))
    dt = np.dtype(fields)
    if len(buf) - offset >= dt.itemsize * count:
        arr = np.frombuffer(buf, dt, count, offset)
        if all((arr[f"{n}__n"] == k).all() for (n, _, c), k in
               zip([p for p in props if p[2] is not None], sizes, strict=True)):
            return {n: arr[n] for n, _, _ in props}, offset + dt.itemsize * count
    cols: dict[str, list] = {n: [] for n, _, _ in props}  # mixed lengths: record by record
    for _ in range(count):
        for name, typ, ctyp in props:
            if ctyp is None:
                cols[name].append(np.frombuffer(buf, e + typ, 1, offset)[0])
                offset += np.dtype(typ).itemsize
            else:
                k = int(np.frombuffer(buf, e + ctyp, 1, offset)[0])
                offset += np.dtype(ctyp).itemsize
                cols[name].append(np.frombuffer(buf, e + typ, k, offset))
                offset += k * np.dtype(typ).itemsize
    return {n: (v if c is not None else np.array(v, t)) for (n, t, c), v in
            zip(props, cols.values(), strict=True)}, offset


def _ascii_element(tokens: list, pos: int, count: int, props: list) -> tuple[dict, int]:
    if all(c is None for _, _, c in props):
        block = np.array(tokens[pos:pos + count * len(props)], dtype=np.float64)
        block = block.reshape(count, len(props))
        return {n: block[:, k].astype(t) for k, (n, t, _) in enumerate(props)}, \
            pos + count * len(props)
    cols: dict[str, list] = {n: [] for n, _, _ in props}
    for _ in range(count):
        for name, typ, ctyp in props:
            if ctyp is None:
                cols[name].append(float(tokens[pos]))
                pos += 1
            else:
                k = int(tokens[pos])
                cols[name].append(np.array(tokens[pos + 1:pos + 1 + k], np.float64).astype(typ))
                pos += 1 + k
    return {n: (v if c is not None else np.array(v, t)) for (n, t, c), v in
            zip(props, cols.values(), strict=True)}, pos


def _fan(lists: Any) -> np.ndarray:
    """Triangles `(F', 3)` from polygons: a `(F, k)` array or a list of index arrays."""
    if isinstance(lists, np.ndarray) and lists.ndim == 2:
        k = lists.shape[1]
        if k < 3:
            return np.zeros((0, 3), np.int64)
        tris = [lists[:, [0, j, j + 1]] for j in range(1, k - 1)]
        return np.stack(tris, 1).reshape(-1, 3).astype(np.int64)
    tris = [[p[0], p[j], p[j + 1]] for p in lists for j in range(1, len(p) - 1)]
    return np.array(tris, np.int64).reshape(-1, 3)


def write_ply(path: str | os.PathLike, props: list[tuple[str, str]], fields: dict[str, Any],
              faces: np.ndarray, comment: str = "") -> Path:
    """Binary little-endian PLY with vertex `props` `[(name, "f4" | "u1" | ...)]` in that order
    (values from `fields`), and faces `(F, 3)` as `list uchar int vertex_indices`; written
    atomically (`msq_hsi.atomic`)."""
    path = Path(path)
    n = len(next(iter(fields.values())))
    vert = np.empty(n, np.dtype([(name, "<" + t) for name, t in props]))
    for name, _ in props:
        vert[name] = fields[name]
    face = np.empty(len(faces), np.dtype([("n", "u1"), ("v", "<i4", (3,))]))
    face["n"], face["v"] = 3, faces
    header = ["ply", "format binary_little_endian 1.0", *([f"comment {comment}"] * bool(comment)),
              f"element vertex {n}", *(f"property {_PLY_NAMES[t]} {name}" for name, t in props),
              f"element face {len(faces)}", "property list uchar int vertex_indices",
              "end_header"]
    with atomic_open(path) as fh:
        fh.write(("\n".join(header) + "\n").encode("ascii"))
        fh.write(vert.tobytes())
        fh.write(face.tobytes())
    return path
