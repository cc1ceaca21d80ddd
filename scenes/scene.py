"""`Scene`: one triangle mesh of a whole room with labelled object instances.

Conventions: metres, z-up, right-handed, the floor at z = 0 (loaders normalise to this). Every
face belongs to at most one instance (`face_instance[f]`, -1 for none); instances carry a free
label string ("sofa", "wooden_table_02") and its NYU40 class id. The file format (`save`/`load`)
is a plain NPZ plus JSON strings, read with `allow_pickle=False`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import trimesh

from msq_hsi.atomic import atomic_open
from msq_hsi.npz import NumpyFileError, open_npz
from scenes.labels import NYU40_NAMES, nyu40_id

if TYPE_CHECKING:
    from scenes.points import ScenePoints
    from scenes.query import SceneQuery


class SceneError(ValueError):
    """A scene (or scene file) that breaks the `Scene` contract; the message says where."""


@dataclass(frozen=True)
class OrientedBox:
    """An upright box: `centre` (3,), `extents` (3,) full sizes along its own axes, `yaw`
    (radians) of its first axis about z. Furniture stands upright, so yaw is all it needs."""

    centre: np.ndarray
    extents: np.ndarray
    yaw: float

    @property
    def rotation(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def corners(self) -> np.ndarray:
        """The 8 corners `(8, 3)` in the scene frame."""
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
        return self.centre + (signs * self.extents / 2) @ self.rotation.T

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Boolean `(N,)`: points `(N, 3)` inside the box grown by `margin` metres."""
        local = (np.asarray(points) - self.centre) @ self.rotation
        return np.all(np.abs(local) <= self.extents / 2 + margin, axis=-1)


@dataclass
class Instance:
    """One object of a scene: `faces` indexes the scene mesh's faces."""

    id: int
    label: str
    nyu40: int
    faces: np.ndarray
    aabb: np.ndarray = field(default_factory=lambda: np.zeros((2, 3)))  # (2, 3) min, max
    obb: OrientedBox | None = None

    @property
    def nyu40_name(self) -> str:
        return NYU40_NAMES[self.nyu40 - 1] if 1 <= self.nyu40 <= 40 else "unlabelled"

    def __repr__(self) -> str:
        size = "x".join(f"{v:.2f}" for v in self.aabb[1] - self.aabb[0])
        return f"Instance(id={self.id}, label={self.label!r}, nyu40={self.nyu40}, {size} m)"


def _upright_box(vertices: np.ndarray) -> OrientedBox:
    """Smallest-area box in xy (trimesh's 2-D oriented bounds), with the z range."""
    zmin, zmax = vertices[:, 2].min(), vertices[:, 2].max()
    xy = vertices[:, :2]
    if len(np.unique(xy.round(6), axis=0)) < 3:
        lo, hi = xy.min(0), xy.max(0)
        centre_xy, extents_xy, yaw = (lo + hi) / 2, hi - lo, 0.0
    else:
        to_origin, extents_xy = trimesh.bounds.oriented_bounds_2D(xy)
        # to_origin maps points into the box frame; its inverse places the box
        inv = np.linalg.inv(to_origin)
        centre_xy = inv[:2, 2]
        yaw = float(np.arctan2(inv[1, 0], inv[0, 0]))
    return OrientedBox(centre=np.array([*centre_xy, (zmin + zmax) / 2]),
                       extents=np.array([*extents_xy, zmax - zmin]), yaw=yaw)


class Scene:
    """A room: `mesh` (trimesh, vertex colours kept) and labelled `instances`.

    Build one with `Scene(mesh, instances)` where each instance is `(label, face_indices)` or an
    `Instance`; loaders in `scenes.loaders` build them from files.
    """

    def __init__(
        self,
        mesh: trimesh.Trimesh,
        instances: list[Instance] | list[tuple[str, np.ndarray]] = (),  # type: ignore[assignment]
        *,
        name: str = "",
        meta: dict[str, Any] | None = None,
    ) -> None:
        if not isinstance(mesh, trimesh.Trimesh):
            raise SceneError(f"scene {name!r}: expected a trimesh.Trimesh, got {type(mesh)}")
        if len(mesh.faces) == 0:
            raise SceneError(f"scene {name!r}: the mesh has no faces (an empty scene)")
        if not np.isfinite(mesh.vertices).all():
            bad = int(np.argwhere(~np.isfinite(mesh.vertices).all(1))[0, 0])
            raise SceneError(f"scene {name!r}: vertex {bad} is not finite")
        self.mesh = mesh
        self.name = name
        self.meta = dict(meta or {})
        self.face_instance = np.full(len(mesh.faces), -1, dtype=np.int64)
        self.instances: list[Instance] = []
        for k, inst in enumerate(instances):
            if not isinstance(inst, Instance):
                label, faces = inst
                inst = Instance(id=k, label=str(label), nyu40=nyu40_id(str(label)),
                                faces=np.asarray(faces, dtype=np.int64))
            self._add(inst)

    def _add(self, inst: Instance) -> None:
        faces = np.asarray(inst.faces, dtype=np.int64)
        if faces.size == 0:
            raise SceneError(f"scene {self.name!r}: instance {inst.id} ({inst.label}) has no faces")
        if faces.min() < 0 or faces.max() >= len(self.mesh.faces):
            raise SceneError(f"scene {self.name!r}: instance {inst.id} ({inst.label}) names faces "
                             f"outside 0..{len(self.mesh.faces) - 1}")
        taken = self.face_instance[faces] >= 0
        if taken.any():
            other = int(self.face_instance[faces[taken][0]])
            raise SceneError(f"scene {self.name!r}: instance {inst.id} ({inst.label}) shares "
                             f"faces with instance {other}")
        if any(i.id == inst.id for i in self.instances):
            raise SceneError(f"scene {self.name!r}: duplicate instance id {inst.id}")
        verts = self.mesh.vertices[np.unique(self.mesh.faces[faces])]
        inst.faces = faces
        inst.aabb = np.stack([verts.min(0), verts.max(0)])
        inst.obb = _upright_box(verts)
        self.face_instance[faces] = inst.id
        self.instances.append(inst)

    # -- lookups ----------------------------------------------------------------------------
    def __repr__(self) -> str:
        return (f"Scene({self.name!r}, {len(self.mesh.vertices)} vertices, "
                f"{len(self.mesh.faces)} faces, {len(self.instances)} instances)")

    @property
    def bounds(self) -> np.ndarray:
        """`(2, 3)` axis-aligned bounds of the whole scene."""
        return np.asarray(self.mesh.bounds)

    @property
    def floor_height(self) -> float:
        return 0.0

    @property
    def labels(self) -> list[str]:
        return sorted({i.label for i in self.instances})

    def instance(self, instance_id: int) -> Instance:
        for inst in self.instances:
            if inst.id == instance_id:
                return inst
        raise KeyError(f"scene {self.name!r} has no instance {instance_id}; "
                       f"ids: {[i.id for i in self.instances]}")

    def instances_by_label(self, label: str) -> list[Instance]:
        """Instances whose label or NYU40 class name is `label` (case-insensitive)."""
        key = label.strip().lower()
        return [i for i in self.instances if i.label.lower() == key or i.nyu40_name == key]

    def instance_mesh(self, instance_id: int) -> trimesh.Trimesh:
        """The instance's own faces as a mesh (vertex colours kept)."""
        return self._submesh(self.instance(instance_id).faces)

    def _submesh(self, faces: np.ndarray) -> trimesh.Trimesh:
        return self.mesh.submesh([faces], append=True, repair=False)

    @property
    def vertex_instance(self) -> np.ndarray:
        """`(V,)` instance id per vertex (-1 for none; the last face written wins on shared
        vertices)."""
        out = np.full(len(self.mesh.vertices), -1, dtype=np.int64)
        out[self.mesh.faces.reshape(-1)] = np.repeat(self.face_instance, 3)
        return out

    @property
    def vertex_colors(self) -> np.ndarray:
        """`(V, 3)` uint8 RGB (grey where the mesh has none)."""
        visual = self.mesh.visual
        if getattr(visual, "kind", None) == "vertex":
            return np.asarray(visual.vertex_colors)[:, :3].astype(np.uint8)
        if getattr(visual, "kind", None) == "face":
            out = np.full((len(self.mesh.vertices), 3), 160, np.uint8)
            out[self.mesh.faces.reshape(-1)] = np.repeat(
                np.asarray(visual.face_colors)[:, :3], 3, axis=0)
            return out
        return np.full((len(self.mesh.vertices), 3), 160, np.uint8)

    # -- derived objects ---------------------------------------------------------------------
    def points(self, n: int = 8192, seed: int = 0) -> ScenePoints:
        """`n` points sampled uniformly over the surface area, with colour, normal, instance and
        label per point (see `scenes.points.sample_points`)."""
        from scenes.points import sample_points

        return sample_points(self, n, seed=seed)

    @cached_property
    def query(self) -> SceneQuery:
        """Ray and distance queries on the mesh (Open3D's Embree: fastest for many rays)."""
        from scenes.query import SceneQuery

        return SceneQuery(self.mesh)

    @cached_property
    def light_query(self) -> SceneQuery:
        """The same queries through trimesh + embreex when it is installed: about 2 s less to
        start (no Open3D import), the better choice for a few thousand rays (scoring one
        motion), half the speed of `query` for 10^5 rays and more."""
        import trimesh.ray

        from scenes.query import SceneQuery

        if not trimesh.ray.has_embree:
            return self.query
        return SceneQuery(self.mesh, engine="embree")

    # -- file format -------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write `<path>.scene.npz` atomically (temporary name, then rename)."""
        path = Path(path)
        if not path.name.endswith(".scene.npz"):
            path = path.with_name(path.name.removesuffix(".npz") + ".scene.npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        instances = [{"id": i.id, "label": i.label, "nyu40": i.nyu40} for i in self.instances]
        with atomic_open(path) as fh:
            np.savez_compressed(
                fh, vertices=np.asarray(self.mesh.vertices, np.float64),
                faces=np.asarray(self.mesh.faces, np.int64),
                vertex_colors=self.vertex_colors, face_instance=self.face_instance,
                instances=np.str_(json.dumps(instances)), name=np.str_(self.name),
                meta=np.str_(json.dumps(self.meta)),
            )
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Scene:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"scene file not found: {path}")
        try:
            data = open_npz(path, "a scene file (Scene.save: vertices, faces, face_instance, "
                                  "instances)")
        except NumpyFileError as err:
            raise SceneError(str(err)) from None
        with data:
            missing = {"vertices", "faces", "face_instance", "instances"} - set(data.files)
            if missing:
                raise SceneError(f"{path}: not a scene file, missing {sorted(missing)}")
            mesh = trimesh.Trimesh(data["vertices"], data["faces"],
                                   vertex_colors=data["vertex_colors"], process=False)
            face_instance = data["face_instance"]
            records = json.loads(str(data["instances"]))
            name = str(data["name"]) if "name" in data.files else path.stem
            meta = json.loads(str(data["meta"])) if "meta" in data.files else {}
        # one stable sort groups the faces of every instance (ascending, as flatnonzero would)
        # instead of a full pass over face_instance per instance
        order = np.argsort(face_instance, kind="stable")
        ids = np.array([r["id"] for r in records], dtype=face_instance.dtype)
        ordered = face_instance[order]
        lo, hi = (np.searchsorted(ordered, ids, side=side) for side in ("left", "right"))
        instances = [Instance(id=r["id"], label=r["label"], nyu40=r["nyu40"], faces=order[a:b])
                     for r, a, b in zip(records, lo, hi, strict=True)]
        return cls(mesh, instances, name=name, meta=meta)
