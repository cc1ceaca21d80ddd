"""Procedural furnished rooms, the embedded default scene source, and the built-in demo rooms.

`generate_room(seed, config)` draws a room (3.5-7 m a side, walls, usually a door gap) of one
type (living room, bedroom, office, dining room, bathroom) and furnishes it: sofa, bed, desks,
bookshelves, cabinets and wardrobes with their backs to a wall; tables in free space with chairs
around them; coffee tables, nightstands and desk chairs next to what they serve. Every candidate
must lie inside the room, keep `clearance` from unrelated footprints (`group_gap` within a group
such as a table and its chairs), keep the door free, and keep every object reachable on foot: a
floor occupancy grid at body height (`reachability`) is searched from the door (or the room
centre) after each placement. The result is a `Layout`; `generate_scene` builds it.

`demo_scene("demo:living_room")` (also "demo:bedroom", "demo:office") is a fixed hand-made
layout of primitives: the same bytes on every machine, whatever real models are installed. The
demo rooms live in `scenes.demo`, the placement checks (`boxes_overlap`, `box_inside`,
`reachability`) in `scenes.placement`. `scene_from_config` reads the hydra group `scene`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, fields
from functools import lru_cache
from typing import Any

import numpy as np

from scenes import furniture, models
from scenes.demo import demo_scene, list_demo_scenes
from scenes.layout import (
    Door,
    Layout,
    PlacedObject,
    Room,
    build_scene,
    footprint_box,
    load_layout,
    yaw_matrix,
)
from scenes.placement import box_inside, boxes_overlap, reachability
from scenes.scene import OrientedBox, Scene

ROOM_TYPES = ("living_room", "bedroom", "office", "dining", "bathroom")
WALL_YAW = {"south": 0.0, "north": 180.0, "west": -90.0, "east": 90.0}  # back to that wall
FACING_IN = {"+y": 180.0, "-y": 0.0, "+x": 90.0, "-x": -90.0}  # yaw that faces back to the anchor
# primitives that a Poly Haven model can stand in for (RoomConfig.real_models)
REAL_MODELS = {"sofa": "sofa_03", "table": "wooden_table_02", "stool": "painted_wooden_stool",
               "bookshelf": "wooden_bookshelf_worn", "cabinet": "painted_wooden_cabinet"}


@dataclass
class RoomConfig:
    """Generator parameters (hydra group `scene`, key `generator`); lengths in metres. `counts`
    overrides how many of a piece a room type gets: {"living_room.armchair": [0, 2], ...}."""

    room_type: str | None = None  # None: drawn from room_types
    room_types: list[str] = field(default_factory=lambda: ["living_room", "bedroom", "office",
                                                           "dining"])
    width: list[float] = field(default_factory=lambda: [3.5, 7.0])
    depth: list[float] = field(default_factory=lambda: [3.5, 7.0])
    height: list[float] = field(default_factory=lambda: [2.5, 3.0])
    wall_thickness: float = 0.1
    door_probability: float = 0.9
    door_width: float = 0.9
    door_keepout: float = 0.9  # free depth in front of the door
    wall_gap: float = 0.02  # between a wall-standing piece and its wall
    clearance: float = 0.15  # between unrelated footprints
    group_gap: float = 0.03  # within a group
    body_radius: float = 0.22  # of the walking body disc
    reach: float = 0.15  # how far beyond the body disc an object may be to count as reached
    grid_resolution: float = 0.05
    real_models: float = 0.0  # probability a piece with a Poly Haven model uses it (if present)
    counts: dict[str, list[int]] = field(default_factory=dict)
    max_attempts: int = 40  # per piece
    room_attempts: int = 20  # per room, when a required piece does not fit


def _plain(v: Any) -> Any:
    """Plain dicts and lists from mappings and sequences (OmegaConf nodes included)."""
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, Sequence) and not isinstance(v, str):
        return [_plain(x) for x in v]
    return v


def room_config(data: Mapping[str, Any] | RoomConfig | None = None) -> RoomConfig:
    """A RoomConfig from a mapping (e.g. a hydra/OmegaConf node), checked: unknown keys raise
    KeyError, bad room types and ranges ValueError."""
    if isinstance(data, RoomConfig):
        data = {f.name: getattr(data, f.name) for f in fields(RoomConfig)}
    data = _plain(dict(data or {}))
    names = {f.name for f in fields(RoomConfig)}
    if unknown := set(data) - names:
        raise KeyError(f"scene generator: unknown keys {sorted(unknown)}; known {sorted(names)}")
    cfg = RoomConfig(**data)
    for t in [cfg.room_type] if cfg.room_type else cfg.room_types:
        if t not in ROOM_TYPES:
            raise ValueError(f"scene generator: unknown room type {t!r}; known {ROOM_TYPES}")
    for name in ("width", "depth", "height"):
        r = getattr(cfg, name)
        if len(r) != 2 or not 0 < r[0] <= r[1]:
            raise ValueError(f"scene generator: {name} must be [low, high] with 0 < low <= high, "
                             f"got {r}")
    if min(cfg.width[0], cfg.depth[0]) < 2 * cfg.body_radius + 0.5:
        raise ValueError(f"scene generator: rooms narrower than {2 * cfg.body_radius + 0.5} m "
                         f"leave no walking space")
    return cfg


@lru_cache(maxsize=256)
def _model_bounds(name: str) -> tuple[tuple[float, ...], ...]:
    return tuple(map(tuple, models.load_model(name).bounds))


def local_bounds(obj: PlacedObject) -> np.ndarray:
    """`(2, 3)` object-frame bounds of a generator or model object."""
    if obj.generator:
        return np.asarray(furniture.make_furniture(obj.generator, obj.params).bounds)
    return np.asarray(_model_bounds(obj.model))  # type: ignore[arg-type]


# -- the generator --------------------------------------------------------------------------------
@dataclass
class _Item:
    obj: PlacedObject
    box: OrientedBox
    group: int


class _Planner:
    """Places pieces one at a time, keeping the layout valid after each."""

    def __init__(self, room: Room, cfg: RoomConfig, rng: np.random.Generator) -> None:
        self.room, self.cfg, self.rng = room, cfg, rng
        self.items: list[_Item] = []
        self.keepout: list[OrientedBox] = []
        self.groups = 0
        if frame := room.door_frame():
            centre = frame[0] + frame[1] * cfg.door_keepout / 2
            self.keepout.append(OrientedBox(np.array([*centre, 1.0]),
                                            np.array([cfg.door_width + 0.3, cfg.door_keepout, 2.0]),
                                            math.radians(WALL_YAW[room.door.wall])))  # type: ignore

    def count(self, room_type: str, kind: str, lo: int, hi: int) -> int:
        lo, hi = self.cfg.counts.get(f"{room_type}.{kind}", [lo, hi])
        return int(self.rng.integers(lo, hi + 1))

    def template(self, kind: str) -> tuple[PlacedObject, np.ndarray]:
        """A new piece of `kind` (seeded parameters, or a real model) and its local bounds."""
        label = furniture.KINDS[kind].label
        if self.cfg.real_models > 0 and kind in REAL_MODELS:
            use = self.rng.random() < self.cfg.real_models  # drawn even if absent: same stream
            if use and REAL_MODELS[kind] in models.polyhaven_models():
                obj = PlacedObject(label, (0.0, 0.0), model=f"polyhaven:{REAL_MODELS[kind]}")
                return obj, local_bounds(obj)
        obj = PlacedObject(label, (0.0, 0.0), generator=kind,
                           params=furniture.sample_params(kind, self.rng))
        return obj, local_bounds(obj)

    def try_place(self, obj: PlacedObject, lb: np.ndarray, xy: np.ndarray, yaw: float,
                  group: int) -> PlacedObject | None:
        obj.position = tuple(round(float(v), 3) for v in xy)
        obj.yaw = round(float(yaw) % 360.0, 1)
        box = footprint_box(obj, lb)
        if not box_inside(box, self.room, 0.005):
            return None
        for it in self.items:
            if boxes_overlap(box, it.box, self.cfg.group_gap if it.group == group
                             else self.cfg.clearance):
                return None
        if any(boxes_overlap(box, k) for k in self.keepout):
            return None
        boxes = [it.box for it in self.items] + [box]
        if not reachability(self.room, boxes, self.cfg.body_radius, self.cfg.grid_resolution,
                            self.cfg.reach).all_reachable:
            return None
        self.items.append(_Item(obj, box, group))
        return obj

    def new_group(self) -> int:
        self.groups += 1
        return self.groups

    def wall(self, kind: str) -> PlacedObject | None:
        """Against a random wall (weighted by length), back to it."""
        obj, lb = self.template(kind)
        w, d = lb[1, :2] - lb[0, :2]
        lengths = {"south": self.room.width, "north": self.room.width,
                   "west": self.room.depth, "east": self.room.depth}
        names = list(lengths)
        p = np.array([lengths[n] for n in names]) / sum(lengths.values())
        group = self.new_group()
        for _ in range(self.cfg.max_attempts):
            wall = names[int(self.rng.choice(4, p=p))]
            half = lengths[wall] / 2 - w / 2 - 0.01
            if half < 0:
                continue
            along = self.rng.uniform(-half, half)
            inset = (self.room.depth if wall in ("south", "north") else self.room.width) / 2 \
                - d / 2 - self.cfg.wall_gap
            xy = {"south": (along, -inset), "north": (along, inset), "west": (-inset, along),
                  "east": (inset, along)}[wall]
            if placed := self.try_place(obj, lb, np.array(xy), WALL_YAW[wall], group):
                return placed
        return None

    def free(self, kind: str, jitter: float = 0.0) -> PlacedObject | None:
        """Anywhere in the room, yaw a multiple of 90 degrees plus up to `jitter`."""
        obj, lb = self.template(kind)
        r = float(np.hypot(*(lb[1, :2] - lb[0, :2]))) / 2
        half = np.array([self.room.width, self.room.depth]) / 2 - r
        group = self.new_group()
        for _ in range(self.cfg.max_attempts):
            xy = self.rng.uniform(-np.maximum(half, 0), np.maximum(half, 0))
            yaw = 90.0 * int(self.rng.integers(4)) + self.rng.uniform(-jitter, jitter)
            if placed := self.try_place(obj, lb, xy, yaw, group):
                return placed
        return None

    def beside(self, kind: str, anchor: PlacedObject, side: str, gap: float,
               along: float | Callable[[float, float], float] = 0.0,
               yaw: float | None = None) -> PlacedObject | None:
        """Next to `anchor`, on its `side` ("+x", "-x", "+y", "-y" in its frame) `gap` m from
        its footprint, shifted `along` that side (m, or a function of the new piece's extents
        (ex, ey) in the anchor's frame); `yaw` relative to the anchor, default facing it."""
        obj, lb = self.template(kind)
        w, d = lb[1, :2] - lb[0, :2]
        rel = FACING_IN[side] if yaw is None else yaw
        c, s = abs(math.cos(math.radians(rel))), abs(math.sin(math.radians(rel)))
        ex, ey = c * w + s * d, s * w + c * d
        aw, ad = self.size(anchor)
        shift = along(ex, ey) if callable(along) else along
        sign = 1.0 if side[0] == "+" else -1.0
        vec = ((shift, sign * (ad / 2 + gap + ey / 2)) if side[1] == "y"
               else (sign * (aw / 2 + gap + ex / 2), shift))
        xy = np.asarray(anchor.position[:2]) + yaw_matrix(anchor.yaw) @ np.asarray(vec)
        group = next(it.group for it in self.items if it.obj is anchor)
        return self.try_place(obj, lb, xy, anchor.yaw + rel, group)

    def size(self, obj: PlacedObject) -> np.ndarray:
        """(width, depth) of a placed piece's footprint, in its own frame."""
        return next(it.box.extents[:2] for it in self.items if it.obj is obj)


def _table_group(P: _Planner, rt: str, lo: int, hi: int) -> PlacedObject | None:
    table = P.free("table")
    if table is None:
        return None
    w = float(P.size(table)[0])
    per_side = max(1, min(3, int(w // 0.6)))  # about 0.6 m of table edge per diner
    seats = [(side, w * ((k + 0.5) / per_side - 0.5)) for side in ("-y", "+y")
             for k in range(per_side)] + [("+x", 0.0), ("-x", 0.0)]
    n = P.count(rt, "chair", lo, hi)
    for i in sorted(P.rng.permutation(len(seats))[:n]):
        P.beside("chair", table, seats[int(i)][0], 0.07, seats[int(i)][1])
    return table


# optional pieces per room type: (kind, fewest, most); "table" is a table with chairs around it,
# "desk" a desk with its chair; a `counts` entry "<room type>.<kind>" overrides the range
_EXTRAS: dict[str, tuple[tuple[str, int, int], ...]] = {
    "living_room": (("bookshelf", 0, 1), ("cabinet", 0, 1), ("table", 0, 1), ("stool", 0, 1)),
    "bedroom": (("wardrobe", 1, 1), ("cabinet", 0, 1), ("bookshelf", 0, 1), ("desk", 0, 1),
                ("armchair", 0, 1)),
    "office": (("bookshelf", 1, 2), ("cabinet", 0, 2), ("sofa", 0, 1), ("table", 0, 1)),
    "dining": (("cabinet", 0, 2), ("bookshelf", 0, 1), ("bench", 0, 1), ("stool", 0, 2)),
    "bathroom": (("cabinet", 0, 1), ("bench", 0, 1), ("stool", 0, 1)),
}
_FREE_JITTER = {"stool": 30.0, "armchair": 20.0}  # free-standing kinds: yaw jitter (deg)


def _desk(P: _Planner) -> PlacedObject | None:
    if desk := P.wall("desk"):
        P.beside("chair", desk, "+y", 0.1)
    return desk


def _furnish(P: _Planner, rt: str) -> bool:
    """Furnish one room type: its required pieces (False when they do not fit), then extras."""
    if rt == "living_room":
        if (sofa := P.wall("sofa")) is None:
            return False
        if table := P.beside("coffee_table", sofa, "+y", 0.45, yaw=0.0):
            for side in ["+x", "-x"][: P.count(rt, "armchair", 1, 2)]:
                P.beside("armchair", table, side, 0.35)
    elif rt == "bedroom":
        if (bed := P.wall("bed")) is None:
            return False
        bl = float(P.size(bed)[1])
        for side in ["-x", "+x"][: P.count(rt, "nightstand", 1, 2)]:  # at the head, same way
            P.beside("nightstand", bed, side, 0.03, lambda ex, ey: -bl / 2 + ey / 2, yaw=0.0)
    elif rt == "office":
        if not any([_desk(P) for _ in range(P.count(rt, "desk", 1, 2))]):  # try every desk
            return False
    elif rt == "dining":
        if _table_group(P, rt, 4, 6) is None:
            return False
    elif P.wall("toilet") is None:  # bathroom
        return False
    for kind, lo, hi in _EXTRAS[rt]:
        for _ in range(P.count(rt, kind, lo, hi)):
            if kind == "table":
                _table_group(P, rt, 2, 4)
            elif kind == "desk":
                _desk(P)
            elif kind in _FREE_JITTER:
                P.free(kind, _FREE_JITTER[kind])
            else:
                P.wall(kind)
    return True


def generate_room(seed: int, config: RoomConfig | Mapping[str, Any] | None = None) -> Layout:
    """A furnished room as a Layout; equal seeds (and configs) give equal layouts."""
    cfg = room_config(config)
    rng = np.random.default_rng(seed)
    for _ in range(cfg.room_attempts):
        rt = cfg.room_type or cfg.room_types[int(rng.integers(len(cfg.room_types)))]
        w, d = (round(float(rng.uniform(*r)), 2) for r in (cfg.width, cfg.depth))
        room = Room(w, d, round(float(rng.uniform(*cfg.height)), 2), cfg.wall_thickness)
        if rng.random() < cfg.door_probability:
            wall = ("south", "north", "west", "east")[int(rng.integers(4))]
            half = (w if wall in ("south", "north") else d) / 2 - cfg.door_width / 2 - 0.15
            room.door = Door(wall, round(float(rng.uniform(-half, half)), 2), cfg.door_width)
        planner = _Planner(room, cfg, rng)
        if _furnish(planner, rt):
            return Layout(room, [it.obj for it in planner.items], name=f"procedural_{seed}",
                          meta={"source": "procedural", "seed": seed, "room_type": rt})
    raise RuntimeError(f"seed {seed}: could not furnish a room in {cfg.room_attempts} attempts "
                       f"(rooms too small for the required pieces?)")


def generate_scene(seed: int, config: RoomConfig | Mapping[str, Any] | None = None) -> Scene:
    """`build_scene(generate_room(seed, config))`."""
    return build_scene(generate_room(seed, config))


@dataclass
class SceneConfig:
    """The hydra group `scene` (configs/scene/*.yaml): where the scene comes from."""

    source: str = "procedural"  # "procedural", "demo:<name>", a layout .json or a .scene.npz
    seed: int = 0
    generator: RoomConfig = field(default_factory=RoomConfig)


def scene_from_config(cfg: SceneConfig | Mapping[str, Any]) -> Scene:
    """The `scene` config group: `source` "procedural" (with `seed` and `generator`), a demo
    name ("demo:living_room"), a layout JSON path or a `.scene.npz` path."""
    if isinstance(cfg, SceneConfig):
        cfg = {"source": cfg.source, "seed": cfg.seed, "generator": cfg.generator}
    source = str(cfg.get("source", "procedural"))
    if source == "procedural":
        return generate_scene(int(cfg.get("seed", 0)), room_config(cfg.get("generator")))
    if source.startswith("demo:"):
        return demo_scene(source)
    if source.endswith(".json"):
        return load_layout(source)
    if source.endswith(".scene.npz"):
        return Scene.load(source)
    raise ValueError(f"scene source {source!r}: expected 'procedural', a demo name "
                     f"{list_demo_scenes()}, a layout .json or a .scene.npz (other mesh files "
                     f"go through the scene loaders)")

