"""Spatial relations between a scene's objects, referring expressions and their resolver.

Objects are the instances other than walls, floors and ceilings, each with a `noun` (its label,
lower case, underscores and trailing numbers dropped: "wooden_table_02" -> "wooden table") and
its upright box (`Instance.obb`). Relations, all from the boxes' footprints (`gap` is the
distance between two footprint rectangles, 0 when they touch or overlap):
- "next to" the anchor: gap <= `next_gap` (0.35 m);
- "near" the anchor: gap <= `near_gap` (1.0 m);
- "facing" the anchor: the object has a front (layout scenes: `scenes.approach.object_front`)
  and the anchor's centre lies within `facing_deg` of it, at most `facing_range` away;
- "in the corner": the footprint within `corner_gap` of two perpendicular walls (rooms with a
  `scene.meta["room"]` record);
- "near the door": gap from the footprint to the door's centre <= `door_range` (rooms whose
  record has a door);
- "closest to" / "farthest from" the anchor (an object noun, or the door): the smallest
  (largest) gap to an anchor among the objects with the target's noun, ahead of the runner-up
  by at least `superlative_margin`.
The anchor of a relation is a noun: "the chair next to the desk" holds for a chair next to any
desk, so a reference is a predicate on the scene, and `resolve` lists the objects it picks out.
A generated reference is kept only when `resolve` returns exactly its target, and still does
with every threshold moved by `stable_margin` metres (`stable_deg` degrees) either way: a
reader that measures the same room slightly differently (a mesh box against the layout's, float
rounding at a threshold) reads the same target back.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from scenes.approach import object_front
from scenes.labels import NYU40_ID
from scenes.placement import boxes_overlap

if TYPE_CHECKING:
    from scenes.scene import OrientedBox, Scene

STRUCTURE = {NYU40_ID["wall"], NYU40_ID["floor"], NYU40_ID["ceiling"]}
RELATIONS = ("next to", "facing", "near", "in the corner", "near the door", "closest to",
             "farthest from")
NEEDS_ANCHOR = {"next to", "facing", "near", "closest to", "farthest from"}
SUPERLATIVES = {"closest to", "farthest from"}


@dataclass(frozen=True)
class RelationConfig:
    """Thresholds of the relations (module docstring), metres and degrees."""

    next_gap: float = 0.35
    near_gap: float = 1.0
    facing_deg: float = 30.0
    facing_range: float = 3.5
    corner_gap: float = 0.5
    door_range: float = 1.2
    superlative_margin: float = 0.3
    stable_margin: float = 0.03
    stable_deg: float = 3.0

    def shifted(self, sign: float) -> RelationConfig:
        """Every threshold moved by the stable margins, outward (`sign` +1: more objects
        qualify, superlatives tie more easily) or inward (-1)."""
        m, d = sign * self.stable_margin, sign * self.stable_deg
        return RelationConfig(self.next_gap + m, self.near_gap + m, self.facing_deg + d,
                              self.facing_range + m, self.corner_gap + m, self.door_range + m,
                              max(0.0, self.superlative_margin + m), 0.0, 0.0)


@dataclass(frozen=True)
class SceneObject:
    """One referable object: instance `id`, `noun`, footprint `box`, `front` `(2,)` or None."""

    id: int
    noun: str
    box: OrientedBox
    front: np.ndarray | None

    @property
    def centre(self) -> np.ndarray:
        return np.asarray(self.box.centre[:2], float)

    def corners(self) -> np.ndarray:
        """`(4, 2)` footprint corners."""
        return self.box.corners()[::2, :2][[0, 1, 3, 2]]


@dataclass(frozen=True)
class Reference:
    """A referring expression: `noun`, optional `relation` (one of `RELATIONS`) and `anchor`
    noun ("desk"; "door" for "near the door"; None for "in the corner"). `target_id` is the
    instance it was made for; `resolve` does not read it."""

    target_id: int
    noun: str
    relation: str | None = None
    anchor: str | None = None


def noun_of(label: str) -> str:
    """The words a sentence uses for an instance label ("wooden_table_02" -> "wooden table")."""
    words = re.sub(r"[_\-]+", " ", label.strip().lower())
    words = re.sub(r"(\s+\d+)+$", "", words)
    return re.sub(r"\s+", " ", words).strip() or "object"


def scene_objects(scene: Scene) -> list[SceneObject]:
    """Every instance except walls, floors and ceilings, as `SceneObject`s."""
    return [SceneObject(i.id, noun_of(i.label), i.obb, object_front(scene, i.id))
            for i in scene.instances if i.nyu40 not in STRUCTURE and i.obb is not None]


def _segment_point(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = float(np.clip((p - a) @ ab / max(float(ab @ ab), 1e-12), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def _inside(p: np.ndarray, box: OrientedBox) -> bool:
    local = np.abs((p - box.centre[:2]) @ box.rotation[:2, :2])
    return bool(np.all(local <= box.extents[:2] / 2 + 1e-9))


def gap(a: SceneObject, b: SceneObject) -> float:
    """Distance (m) between two footprint rectangles (0 when they touch or overlap): for
    disjoint convex polygons the closest pair involves a corner of one of them."""
    if boxes_overlap(a.box, b.box):  # separating-axis test on the footprints
        return 0.0
    ca, cb = a.corners(), b.corners()
    edges_a = list(zip(ca, np.roll(ca, -1, axis=0), strict=True))
    edges_b = list(zip(cb, np.roll(cb, -1, axis=0), strict=True))
    d = min(_segment_point(p, *e) for p in ca for e in edges_b)
    return min(d, min(_segment_point(p, *e) for p in cb for e in edges_a))


def _point_gap(obj: SceneObject, p: np.ndarray) -> float:
    if _inside(p, obj.box):
        return 0.0
    c = obj.corners()
    return min(_segment_point(p, a, b) for a, b in zip(c, np.roll(c, -1, axis=0), strict=True))


def door_centre(scene: Scene) -> np.ndarray | None:
    """`(2,)` centre of the door gap from `scene.meta["room"]`, or None."""
    room = (scene.meta or {}).get("room")
    door = room.get("door") if isinstance(room, Mapping) else None
    if not isinstance(door, Mapping):
        return None
    w, d, o = room["width"] / 2, room["depth"] / 2, float(door.get("offset", 0.0))
    return {"south": np.array([o, -d]), "north": np.array([o, d]), "west": np.array([-w, o]),
            "east": np.array([w, o])}.get(str(door.get("wall")))


def in_corner(scene: Scene, obj: SceneObject, cfg: RelationConfig) -> bool:
    room = (scene.meta or {}).get("room")
    if not isinstance(room, Mapping):
        return False
    c = obj.corners()
    wx, wy = room["width"] / 2 - np.abs(c[:, 0]), room["depth"] / 2 - np.abs(c[:, 1])
    # a wall in x and a wall in y, on the same corner side of the footprint
    for sx in (-1, 1):
        for sy in (-1, 1):
            near_x = (wx[np.sign(c[:, 0]) == sx] <= cfg.corner_gap).any()
            near_y = (wy[np.sign(c[:, 1]) == sy] <= cfg.corner_gap).any()
            if near_x and near_y:
                return True
    return False


def _gap(a: SceneObject, b: SceneObject, cache: dict | None) -> float:
    if cache is None:
        return gap(a, b)
    key = (min(a.id, b.id), max(a.id, b.id))
    if key not in cache:
        cache[key] = gap(a, b)
    return cache[key]


def holds(scene: Scene, relation: str, obj: SceneObject, anchor: SceneObject | None,
          cfg: RelationConfig | None = None, cache: dict | None = None) -> bool:
    """Whether `obj` stands in `relation` to `anchor` (a pairwise relation; "closest to" is
    decided over a set by `resolve`, here it means "near"). `cache`: a dict that keeps the
    footprint gaps between calls on the same scene."""
    cfg = cfg or RelationConfig()
    if relation == "in the corner":
        return in_corner(scene, obj, cfg)
    if relation == "near the door":
        door = door_centre(scene)
        return door is not None and _point_gap(obj, door) <= cfg.door_range
    if anchor is None or anchor.id == obj.id:
        return False
    if relation == "next to":
        return _gap(obj, anchor, cache) <= cfg.next_gap
    if relation in ("near", "closest to", "farthest from"):
        return _gap(obj, anchor, cache) <= cfg.near_gap
    if relation == "facing":
        if obj.front is None:
            return False
        to = anchor.centre - obj.centre
        dist = float(np.linalg.norm(to))
        if dist < 1e-6 or dist > cfg.facing_range:
            return False
        return float(obj.front @ to / dist) >= math.cos(math.radians(cfg.facing_deg))
    raise ValueError(f"unknown relation {relation!r}; known: {RELATIONS}")


def resolve(scene: Scene, ref: Reference, cfg: RelationConfig | None = None,
            objects: list[SceneObject] | None = None, cache: dict | None = None) -> list[int]:
    """Instance ids that `ref` picks out in `scene` (ignoring `ref.target_id`); `objects` and
    `cache` (see `holds`) save work over many calls on one scene."""
    cfg = cfg or RelationConfig()
    objects = objects if objects is not None else scene_objects(scene)
    same = [o for o in objects if o.noun == ref.noun]
    if ref.relation is None:
        return [o.id for o in same]
    anchors = [o for o in objects if o.noun == ref.anchor] if ref.relation in NEEDS_ANCHOR \
        else [None]
    if ref.relation in SUPERLATIVES:
        return _superlative(scene, ref, same, anchors, cfg, cache)
    return [o.id for o in same if any(holds(scene, ref.relation, o, a, cfg, cache)
                                      for a in anchors)]


def _superlative(scene: Scene, ref: Reference, same: list[SceneObject],
                 anchors: list[SceneObject], cfg: RelationConfig, cache: dict | None,
                 ) -> list[int]:
    """The object of `same` closest to (farthest from) the anchors, or every one within
    `superlative_margin` of the best when the choice is not clear."""
    door = door_centre(scene) if ref.anchor == "door" else None
    if door is not None:
        d = [(_point_gap(o, door), o.id) for o in same]
    else:
        d = [(min(_gap(o, a, cache) for a in anchors if a.id != o.id), o.id) for o in same
             if any(a.id != o.id for a in anchors)]
    if not d:
        return []
    sign = -1.0 if ref.relation == "farthest from" else 1.0
    d = sorted((sign * g, i) for g, i in d)
    return [i for g, i in d if g - d[0][0] < cfg.superlative_margin]


def references(scene: Scene, target_id: int, cfg: RelationConfig | None = None) -> list[Reference]:
    """Every reference to `target_id` that `resolve` maps back to exactly that instance: the
    bare noun when it is unique in the room, else the noun with each relation and anchor noun
    (other than its own noun) that singles it out, in `RELATIONS` order."""
    cfg = cfg or RelationConfig()
    objects, cache = scene_objects(scene), {}
    target = next((o for o in objects if o.id == target_id), None)
    if target is None:
        raise KeyError(f"instance {target_id} is not a referable object of {scene.name!r}")
    bare = Reference(target_id, target.noun)
    if resolve(scene, bare, cfg, objects, cache) == [target_id]:
        return [bare]
    nouns = sorted({o.noun for o in objects} - {target.noun})
    door = ["door"] if door_centre(scene) is not None else []
    out = []
    looser, tighter = cfg.shifted(+1.0), cfg.shifted(-1.0)
    for relation in RELATIONS:
        anchors = (nouns + door if relation in SUPERLATIVES else nouns) \
            if relation in NEEDS_ANCHOR else ["door" if relation == "near the door" else None]
        for anchor in anchors:
            ref = Reference(target_id, target.noun, relation, anchor)
            if all(resolve(scene, ref, c, objects, cache) == [target_id]
                   for c in (cfg, looser, tighter)):
                out.append(ref)
    return out


def refer(scene: Scene, target_id: int, rng: np.random.Generator,
          cfg: RelationConfig | None = None) -> Reference | None:
    """A seeded choice among `references` (relations earlier in `RELATIONS` are likelier: the
    weights halve down the list); None when no reference singles the target out."""
    found = references(scene, target_id, cfg)
    if not found:
        return None
    w = np.array([0.5 ** RELATIONS.index(r.relation) if r.relation else 1.0 for r in found])
    return found[int(rng.choice(len(found), p=w / w.sum()))]
