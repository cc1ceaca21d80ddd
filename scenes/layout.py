"""Layout JSON: a room shell plus placed objects, so a user can compose a scene from their own
models, the furniture generators and the real model sources. `build_scene(layout)` makes the
`Scene`: instance "floor" (NYU40 2), instance "wall" (NYU40 1, all wall pieces), then one
instance per object in order (instance id = 2 + object index).

    {"name": "my room",
     "room": {"width": 5.0, "depth": 4.0, "height": 2.6, "wall_thickness": 0.1,
              "door": {"wall": "south", "offset": -1.2, "width": 0.9, "height": 2.05}},
     "objects": [
       {"label": "sofa", "generator": "sofa", "params": {"width": 2.0}, "position": [0, -1.5],
        "yaw": 0, "scale": 1.0},
       {"label": "stool", "model": "polyhaven:painted_wooden_stool", "position": [1.5, 0.5]},
       {"label": "lamp", "file": "models/lamp.glb", "up": "y", "position": [2, 1.6], "yaw": 90},
       {"label": "couch", "file": "models/couch.obj", "units": "cm", "position": [0, 1.5]}]}

Room frame: the interior floor is [-width/2, width/2] x [-depth/2, depth/2] at z = 0, walls stand
outside it. Walls: "south" (-y), "north" (+y), "west" (-x), "east" (+x); a door's `offset` is
its centre along the wall from the wall's middle (along +x on south/north, +y on west/east).
Objects: `position` [x, y] (or [x, y, z]) of the footprint centre, `yaw` degrees counter-clockwise
(0: front faces +y), `scale` a number or [sx, sy, sz]; exactly one of "generator" (a
`scenes.furniture` kind, with "params"), "model" (a `scenes.models` name) or "file" (a mesh path,
relative to the JSON file's folder); optional "nyu40" overrides the label's class.

A "file" object may say its "units" ("auto" (default), "m", "cm", "mm", "in" or metres per file
unit) and "up" ("auto" (default), "y", "z"); `scenes.mesh_frame` decides what "auto" means (the
size once scaled must be a piece of furniture's, so a layout that writes "scale": 0.01 for a
centimetre model reads it in centimetres once) and reports it once per file with a
`FrameGuessWarning`. Its sit / lie supports are estimated on the placed size, in metres, with a
bounded ray grid (`scenes.models.estimate_supports`); the label names the kind ("couch",
"Settee_02" -> sofa), else the file's name does.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from msq_hsi.atomic import write_atomic
from scenes import furniture, models, room_shell
from scenes.labels import NYU40_ID, label_class, nyu40_id
from scenes.mesh_frame import check_options
from scenes.mesh_io import GREY, vertex_colours
from scenes.room_shell import FLOOR_COLOR
from scenes.scene import Instance, OrientedBox, Scene, SceneError

WALLS = ("south", "north", "west", "east")
WALL_COLOR = (226, 222, 214)


class LayoutError(SceneError):
    """A layout that breaks the format; the message names the field (`objects[3].yaw`)."""


@dataclass
class Door:
    wall: str = "south"
    offset: float = 0.0
    width: float = 0.9
    height: float = 2.05


@dataclass
class Room:
    """Interior `width` (x) by `depth` (y), wall `height`, all metres."""

    width: float
    depth: float
    height: float = 2.6
    wall_thickness: float = 0.1
    door: Door | None = None

    def door_frame(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(centre (2,) of the door gap on the inner wall line, inward unit normal (2,))."""
        if self.door is None:
            return None
        w, d, o = self.width / 2, self.depth / 2, self.door.offset
        return {"south": (np.array([o, -d]), np.array([0.0, 1.0])),
                "north": (np.array([o, d]), np.array([0.0, -1.0])),
                "west": (np.array([-w, o]), np.array([1.0, 0.0])),
                "east": (np.array([w, o]), np.array([-1.0, 0.0]))}[self.door.wall]


@dataclass
class PlacedObject:
    label: str
    position: tuple[float, ...]
    yaw: float = 0.0
    scale: float | tuple[float, float, float] = 1.0
    generator: str | None = None
    params: dict[str, Any] | None = None
    model: str | None = None
    file: str | None = None
    up: str = "auto"
    nyu40: int | None = None
    units: str | float = "auto"

    @property
    def source(self) -> str:
        """"generator:<kind>", "model:<name>" or "file:<path>"."""
        if self.generator:
            return f"generator:{self.generator}"
        return f"model:{self.model}" if self.model else f"file:{self.file}"

    @property
    def scale3(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.scale, float), (3,)).copy()


@dataclass
class Layout:
    room: Room
    objects: list[PlacedObject] = field(default_factory=list)
    name: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types; unset optional fields are left out."""
        room = asdict(self.room)
        if room["door"] is None:
            del room["door"]
        objects = []
        for o in self.objects:
            rec = {k: v for k, v in asdict(o).items() if v is not None}
            rec["position"] = list(o.position)
            if not isinstance(o.scale, int | float):
                rec["scale"] = list(o.scale)
            for key in ("up", "units"):
                if rec.get(key) == "auto":
                    del rec[key]
            objects.append(rec)
        return {"name": self.name, "room": room, "objects": objects, "meta": self.meta}

    def to_json(self, indent: int | None = 1) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_dict(cls, data: Any) -> Layout:
        return _parse(data)

    @classmethod
    def from_json(cls, text: str) -> Layout:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as err:
            raise LayoutError(f"layout: not valid JSON ({err})") from err
        return _parse(data)

    def save(self, path: str | os.PathLike) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        return write_atomic(path, self.to_json())


# -- parsing with field-level errors --------------------------------------------------------------
def _num(v: Any, where: str, positive: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise LayoutError(f"layout {where}: expected a finite number, got {v!r}")
    if positive and v <= 0:
        raise LayoutError(f"layout {where}: must be positive, got {v!r}")
    return float(v)


def _keys(d: Any, where: str, required: set[str], optional: set[str]) -> dict[str, Any]:
    if not isinstance(d, dict):
        raise LayoutError(f"layout {where}: expected an object, got {type(d).__name__}")
    if missing := required - set(d):
        raise LayoutError(f"layout {where}: missing {sorted(missing)}")
    if unknown := set(d) - required - optional:
        raise LayoutError(f"layout {where}: unknown fields {sorted(unknown)}; allowed: "
                          f"{sorted(required | optional)}")
    return d


def _parse_room(d: Any) -> Room:
    d = _keys(d, "room", {"width", "depth"}, {"height", "wall_thickness", "door"})
    room = Room(_num(d["width"], "room.width", True), _num(d["depth"], "room.depth", True),
                _num(d.get("height", 2.6), "room.height", True),
                _num(d.get("wall_thickness", 0.1), "room.wall_thickness", True))
    if d.get("door") is not None:
        dd = _keys(d["door"], "room.door", set(), {"wall", "offset", "width", "height"})
        door = Door(str(dd.get("wall", "south")), _num(dd.get("offset", 0.0), "room.door.offset"),
                    _num(dd.get("width", 0.9), "room.door.width", True),
                    _num(dd.get("height", 2.05), "room.door.height", True))
        if door.wall not in WALLS:
            raise LayoutError(f"layout room.door.wall: {door.wall!r} is not one of {WALLS}")
        length = room.width if door.wall in ("south", "north") else room.depth
        if abs(door.offset) + door.width / 2 > length / 2:
            raise LayoutError(f"layout room.door: a {door.width} m door at offset {door.offset} "
                              f"does not fit in the {length} m {door.wall} wall")
        room.door = door
    return room


def _parse_object(d: Any, i: int) -> PlacedObject:
    w = f"objects[{i}]"
    d = _keys(d, w, {"label", "position"}, {"yaw", "scale", "generator", "params", "model",
                                            "file", "up", "units", "nyu40"})
    if not isinstance(d["label"], str) or not d["label"].strip():
        raise LayoutError(f"layout {w}.label: expected a non-empty string, got {d['label']!r}")
    pos = d["position"]
    if not isinstance(pos, list) or len(pos) not in (2, 3):
        raise LayoutError(f"layout {w}.position: expected [x, y] or [x, y, z], got {pos!r}")
    sources = [k for k in ("generator", "model", "file") if d.get(k) is not None]
    if len(sources) != 1:
        raise LayoutError(f"layout {w}: needs exactly one of 'generator', 'model', 'file'; "
                          f"got {sources or 'none'}")
    scale = d.get("scale", 1.0)
    if isinstance(scale, list):
        if len(scale) != 3:
            raise LayoutError(f"layout {w}.scale: expected a number or [sx, sy, sz]")
        scale = tuple(_num(s, f"{w}.scale[{k}]", True) for k, s in enumerate(scale))
    else:
        scale = _num(scale, f"{w}.scale", True)
    obj = PlacedObject(d["label"], tuple(_num(v, f"{w}.position[{k}]") for k, v in enumerate(pos)),
                       _num(d.get("yaw", 0.0), f"{w}.yaw"), scale, d.get("generator"),
                       d.get("params"), d.get("model"), d.get("file"), d.get("up", "auto"),
                       d.get("nyu40"), d.get("units", "auto"))
    for key in ("generator", "model", "file"):
        if d.get(key) is not None and not isinstance(d[key], str):
            raise LayoutError(f"layout {w}.{key}: expected a string, got {d[key]!r}")
    if obj.generator is not None:
        if obj.params is not None and not isinstance(obj.params, dict):
            raise LayoutError(f"layout {w}.params: expected an object, got {obj.params!r}")
        try:
            furniture.resolve_params(str(obj.generator), obj.params)
        except (KeyError, TypeError, ValueError) as err:
            raise LayoutError(f"layout {w}.generator/params: {err}") from err
    try:
        check_options(obj.units, obj.up, f"layout {w}.")
    except ValueError as err:
        raise LayoutError(str(err)) from err
    if obj.file is None and (d.get("units") is not None or d.get("up") not in (None, "z", "auto")):
        raise LayoutError(f"layout {w}: 'units' and 'up' apply to a 'file' object only")
    if obj.nyu40 is not None and (not isinstance(obj.nyu40, int) or not 0 <= obj.nyu40 <= 40):
        raise LayoutError(f"layout {w}.nyu40: expected an integer 0..40, got {obj.nyu40!r}")
    return obj


def _parse(data: Any) -> Layout:
    data = _keys(data, "(top level)", {"room"}, {"objects", "name", "meta"})
    objects = data.get("objects", [])
    if not isinstance(objects, list):
        raise LayoutError("layout objects: expected a list")
    meta = data.get("meta", {})
    if not isinstance(meta, dict):
        raise LayoutError("layout meta: expected an object")
    return Layout(_parse_room(data["room"]), [_parse_object(o, i) for i, o in enumerate(objects)],
                  str(data.get("name", "")), meta)


# -- geometry -------------------------------------------------------------------------------------
def yaw_matrix(deg: float) -> np.ndarray:
    """(2, 2) rotation by `deg` degrees; exact for multiples of 90 (same bits everywhere)."""
    quarter = deg / 90.0
    if quarter == round(quarter):
        c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][int(round(quarter)) % 4]
    else:
        c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s], [s, c]], dtype=float)


def object_mesh(obj: PlacedObject, base_dir: str | os.PathLike | None = None) -> trimesh.Trimesh:
    """The object's mesh in its own frame (metres, before scale, yaw and position);
    metadata["supports"] holds its sit/lie surfaces (dicts of `Support.to_dict()`), estimated
    at the placed size for real models and files; a file's metadata["frame"] the units and up
    axis it was read with."""
    if obj.generator:
        mesh = furniture.make_furniture(obj.generator, obj.params)
        mesh.metadata["supports"] = mesh.metadata["furniture"]["supports"]
        return mesh  # the primitives' supports scale with the mesh exactly
    if obj.model:
        mesh = models.load_model(obj.model)
        label = mesh.metadata["model"]["label"]
        supports = mesh.metadata["model"]["supports"]
        if np.allclose(obj.scale3, 1.0):  # already estimated at this size when loaded
            mesh.metadata["supports"] = supports
            return mesh
    else:
        path = Path(obj.file)  # type: ignore[arg-type]
        if not path.is_absolute() and base_dir is not None:
            path = Path(base_dir) / path
        mesh = models.load_mesh_file(path, up=obj.up, units=obj.units, label=obj.label,
                                     scale=obj.scale3)
        label = obj.label if label_class(obj.label) else path.stem
        mesh.metadata["file"] = {"label": label, "nyu40": nyu40_id(label)}
    found = models.estimate_supports(mesh, label, scale=obj.scale3)
    mesh.metadata["supports"] = [s.to_dict() for s in found]
    return mesh


def place_points(obj: PlacedObject, xyz: np.ndarray) -> np.ndarray:
    """Object-frame points `(N, 3)` -> scene frame (scale, then yaw, then position)."""
    p = np.asarray(xyz, float) * obj.scale3
    p[:, :2] = p[:, :2] @ yaw_matrix(obj.yaw).T
    return p + np.array([*obj.position[:2], obj.position[2] if len(obj.position) > 2 else 0.0])


def footprint_box(obj: PlacedObject, local_bounds: np.ndarray) -> OrientedBox:
    """The placed object's upright box from its object-frame bounds `(2, 3)`."""
    centre = place_points(obj, local_bounds.mean(0, keepdims=True))[0]
    return OrientedBox(centre=centre, extents=(local_bounds[1] - local_bounds[0]) * obj.scale3,
                       yaw=math.radians(obj.yaw))


def place_support(obj: PlacedObject, s: dict[str, Any]) -> dict[str, Any]:
    """A support (object frame) in the scene frame: `height`, rect `corners` (4, 2), `centre`
    (3,), `extents` (2,), `yaw_rad`, `facing` (2,) unit, the way a seated person looks."""
    x0, y0, x1, y1 = s["rect"]
    z = s["height"]
    corners = place_points(obj, np.array([[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]]))
    facing = yaw_matrix(obj.yaw) @ np.array([0.0, 1.0])
    return {"action": s["action"], "height": float(corners[0, 2]),
            "corners": corners[:, :2].round(6).tolist(),
            "centre": corners.mean(0).round(6).tolist(),
            "extents": (np.array([x1 - x0, y1 - y0]) * obj.scale3[:2]).round(6).tolist(),
            "yaw_rad": math.radians(obj.yaw), "facing": facing.round(9).tolist()}


# -- building a Scene -----------------------------------------------------------------------------
def build_scene(layout: Layout, base_dir: str | os.PathLike | None = None) -> Scene:
    """The layout as a `Scene`. `meta["objects"][str(instance_id)]` holds per object: index,
    label, nyu40, source, kind, position, yaw (deg), scale, `front` (2,) unit (the object's
    +y in the scene), `footprint` {centre, extents, yaw_rad}
    and `supports` (scene-frame, see `place_support`); `meta["layout"]` the layout itself.
    Vertices are rounded to 1 um so that equal layouts give equal bytes on every machine."""
    walls = trimesh.util.concatenate(room_shell.walls(layout.room))
    pieces = [("floor", nyu40_id("floor"), room_shell.floor(layout.room), FLOOR_COLOR),
              ("wall", nyu40_id("wall"), walls, WALL_COLOR)]
    objects: dict[str, Any] = {}
    for i, obj in enumerate(layout.objects):
        try:
            local = object_mesh(obj, base_dir)
        except (KeyError, ValueError) as err:
            raise LayoutError(f"layout objects[{i}] ({obj.label}): {err}") from err
        except FileNotFoundError as err:
            raise type(err)(f"layout objects[{i}] ({obj.label}): {err}") from err
        nyu = obj.nyu40 if obj.nyu40 is not None else nyu40_id(obj.label)
        if nyu == NYU40_ID["otherfurniture"] and obj.nyu40 is None:  # "seat 1": the file's name
            nyu = local.metadata.get("file", {}).get("nyu40", nyu)
        box = footprint_box(obj, np.asarray(local.bounds))
        kind = obj.generator or local.metadata.get("model", {}).get("label", "file")
        objects[str(2 + i)] = {
            "index": i, "label": obj.label, "nyu40": nyu, "source": obj.source, "kind": kind,
            "position": list(obj.position), "yaw": obj.yaw, "scale": obj.scale3.tolist(),
            "front": (yaw_matrix(obj.yaw) @ np.array([0.0, 1.0])).round(9).tolist(),
            "footprint": {"centre": box.centre[:2].round(6).tolist(),
                          "extents": box.extents[:2].round(6).tolist(), "yaw_rad": box.yaw},
            "supports": [place_support(obj, s) for s in local.metadata["supports"]]}
        if "frame" in local.metadata:
            objects[str(2 + i)]["frame"] = local.metadata["frame"]
        placed = trimesh.Trimesh(place_points(obj, local.vertices), local.faces,
                                 vertex_colors=vertex_colours(local), process=False)
        pieces.append((obj.label, nyu, placed, GREY))
    verts, faces, colors, instances, nv, nf = [], [], [], [], 0, 0
    for k, (label, nyu, mesh, color) in enumerate(pieces):
        verts.append(np.asarray(mesh.vertices, float))
        faces.append(np.asarray(mesh.faces, np.int64) + nv)
        colors.append(vertex_colours(mesh, color))
        instances.append(Instance(id=k, label=label, nyu40=nyu,
                                  faces=np.arange(nf, nf + len(mesh.faces))))
        nv, nf = nv + len(mesh.vertices), nf + len(mesh.faces)
    vertices = np.round(np.vstack(verts), 6) + 0.0  # + 0.0 turns -0.0 into 0.0
    mesh = trimesh.Trimesh(vertices, np.vstack(faces), vertex_colors=np.vstack(colors),
                           process=False)
    meta = {"source": layout.meta.get("source", "layout"), "room": asdict(layout.room),
            "objects": objects, "layout": layout.to_dict()}
    return Scene(mesh, instances, name=layout.name, meta=meta)


def read_layout(path: str | os.PathLike) -> Layout:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"layout file not found: {path}")
    try:
        return Layout.from_json(path.read_text())
    except UnicodeDecodeError:
        raise LayoutError(f"{path}: not a text file; expected a layout JSON") from None
    except LayoutError as err:
        raise LayoutError(f"{path}: {err}") from None


def load_layout(path: str | os.PathLike) -> Scene:
    """A layout JSON file as a Scene (relative "file" paths resolve against its folder)."""
    layout = read_layout(path)
    if not layout.name:
        layout.name = Path(path).stem
    return build_scene(layout, base_dir=Path(path).parent)
