"""`ScenePoints`: a point sample of a scene with per-point attributes, the input of stage 1."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
import trimesh


class _Labelled(Protocol):
    id: int
    nyu40: int


class Surface(Protocol):
    """What `sample_points` reads of a scene (`scenes.scene.Scene` has it; this module sits
    below that one and does not import it)."""

    mesh: trimesh.Trimesh
    face_instance: np.ndarray
    instances: Sequence[_Labelled]

    @property
    def vertex_colors(self) -> np.ndarray: ...


@dataclass
class ScenePoints:
    """N scene points: `xyz` `(N, 3)` float32 metres, `rgb` `(N, 3)` float32 in [0, 1],
    `normal` `(N, 3)` float32 unit, `instance` `(N,)` int64 (-1 none), `label` `(N,)` int64
    NYU40 id (0 unlabelled)."""

    xyz: np.ndarray
    rgb: np.ndarray
    normal: np.ndarray
    instance: np.ndarray
    label: np.ndarray

    def __len__(self) -> int:
        return len(self.xyz)

    def select(self, mask: np.ndarray) -> ScenePoints:
        """The points where the boolean or index array `mask` selects."""
        return ScenePoints(self.xyz[mask], self.rgb[mask], self.normal[mask],
                           self.instance[mask], self.label[mask])

    def transformed(self, matrix: np.ndarray) -> ScenePoints:
        """Points moved by the rigid 4x4 `matrix` (normals rotated)."""
        matrix = np.asarray(matrix, dtype=np.float64)
        xyz = self.xyz @ matrix[:3, :3].T + matrix[:3, 3]
        normal = self.normal @ matrix[:3, :3].T
        return replace(self, xyz=xyz.astype(np.float32), normal=normal.astype(np.float32))

    def mask_of(self, instance_id: int) -> np.ndarray:
        return self.instance == instance_id


def sample_points(scene: Surface, n: int = 8192, seed: int = 0) -> ScenePoints:
    """`n` points uniform over the surface area of `scene.mesh` (seeded), with the face's mean
    vertex colour, the face normal, and the face's instance and NYU40 label."""
    if n <= 0:
        raise ValueError(f"number of points must be positive, got {n}")
    mesh = scene.mesh
    xyz, face = trimesh.sample.sample_surface(mesh, n, seed=seed)
    colours = scene.vertex_colors.astype(np.float32) / 255.0
    rgb = colours[mesh.faces[face]].mean(axis=1)
    instance = scene.face_instance[face]
    label = _map_labels(instance, {inst.id: inst.nyu40 for inst in scene.instances})
    return ScenePoints(
        xyz=np.asarray(xyz, np.float32), rgb=rgb.astype(np.float32),
        normal=np.asarray(mesh.face_normals[face], np.float32),
        instance=instance.astype(np.int64), label=label,
    )


def _map_labels(instance: np.ndarray, lookup: dict[int, int]) -> np.ndarray:
    """NYU40 id per point from its instance id (0 where the instance is -1 or unknown)."""
    if not lookup:
        return np.zeros(len(instance), dtype=np.int64)
    ids = np.array(sorted(lookup), dtype=np.int64)
    vals = np.array([lookup[i] for i in ids], dtype=np.int64)
    pos = np.searchsorted(ids, instance)
    pos = np.clip(pos, 0, len(ids) - 1)
    return np.where(ids[pos] == instance, vals[pos], 0)
