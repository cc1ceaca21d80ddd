"""Export a `Scene` to GLB (one node per instance) and to the ScanNet file layout.

GLB: glTF is y-up by specification, so by default the scene is rotated from z-up with the
inverse of `scenes.mesh_io.Y_UP_TO_Z_UP` ((x, y, z) -> (-x, z, y), its own inverse, which
turns a +y front into glTF's +z front); the project's loader (`scenes.loaders.load_scene`)
then gives back the same coordinates. Each instance is one node and one mesh with its vertex
colours (COLOR_0), named Blender-style "<label>.<NNN>" (NNN counts that label from 000;
`scenes.labels.clean_label` strips it again when the file is read back, and the suffix keeps
one node name from being read as a part of another, like "table" and "table_lamp"). Faces
outside every instance go to a node "unlabelled.000". Each mesh's extras hold {"instance_id",
"label", "nyu40"}; the glTF scene's extras hold the scene name and meta.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from msq_hsi.atomic import write_atomic
from scenes.mesh_io import Y_UP_TO_Z_UP
from scenes.scene import Scene

# the inverse of the loader's y-up -> z-up rotation (a rotation, so its transpose)
Z_UP_TO_Y_UP = np.asarray(Y_UP_TO_Z_UP, float).T


def glb_nodes(scene: Scene) -> list[tuple[str, dict[str, Any], np.ndarray]]:
    """(node name, extras, face indices `(F_i,)`) per instance in order, then the faces that
    belong to no instance (if any)."""
    counts: dict[str, int] = {}
    out = []
    groups = [(i.label, i.id, i.nyu40, i.faces) for i in scene.instances]
    loose = np.flatnonzero(scene.face_instance < 0)
    if len(loose):
        groups.append(("unlabelled", -1, 0, loose))
    for label, iid, nyu, faces in groups:
        k = counts.get(label, 0)
        counts[label] = k + 1
        out.append((f"{label}.{k:03d}", {"instance_id": int(iid), "label": label,
                                          "nyu40": int(nyu)}, np.asarray(faces)))
    return out


def scene_to_glb(scene: Scene, y_up: bool = True) -> bytes:
    """The GLB bytes of `scene` (see the module docstring)."""
    out = trimesh.Scene()
    for name, extras, faces in glb_nodes(scene):
        part = scene.mesh.submesh([faces], append=True, repair=False)
        if y_up:
            part.apply_transform(Z_UP_TO_Y_UP)
        part.metadata = dict(extras)
        out.add_geometry(part, node_name=name, geom_name=name)
    out.metadata = {"msq_hsi": {"name": scene.name, "up": "y" if y_up else "z",
                                "meta": scene.meta}}
    return out.export(file_type="glb")


def export_glb(scene: Scene, path: str | os.PathLike, y_up: bool = True) -> Path:
    """Write `scene` as a GLB file (atomically: temporary name, then rename); returns the
    path. `y_up=False` keeps the z-up coordinates (not glTF's convention)."""
    path = Path(path)
    if path.suffix.lower() != ".glb":
        path = path.with_suffix(".glb")
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_atomic(path, scene_to_glb(scene, y_up))


def export_scannet(scene: Scene, folder: str | os.PathLike, scene_id: str = "scene0000_00",
                   **options: Any) -> dict[str, Path]:
    """Write `scene` in the ScanNet layout (`<id>_vh_clean_2.ply`, `.labels.ply`,
    `.aggregation.json`, `.segs.json`, label tsv) via `scenes.scannet.write_scannet`; returns
    its paths by kind. `options` go to the writer."""
    try:
        from scenes.scannet import write_scannet
    except ImportError as err:
        raise ImportError(f"ScanNet export needs scenes.scannet.write_scannet, which is not "
                          f"available here ({err})") from err
    return write_scannet(scene, folder, scene_id, **options)
