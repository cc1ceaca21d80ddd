"""Surfaces to sit and lie on, in the scene frame: from a layout's records or by ray casting.

Procedural and layout scenes carry their supports in `scene.meta["objects"][str(id)]
["supports"]` (`scenes.layout.place_support`). Scans (ScanNet) do not: for instances of the
NYU40 classes chair, sofa, bed and toilet, `estimate_supports` casts a grid of rays straight down
over the instance's box, keeps the first hits on the instance's own upward faces, takes the
most populated 2 cm height band between `min_height` and `max_height` as the seat (or mattress)
and its hits' extent along the box axes as the rectangle. The facing is away from the backrest
(hits well above the seat); without one, along the box side with the most free floor in front.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from scenes.labels import NYU40_ID

if TYPE_CHECKING:
    from scenes.navigation import OccupancyGrid
    from scenes.scene import Instance, Scene

# NYU40 classes a scan's instance may be sat or lain on, and which actions each affords
SUPPORT_CLASSES: dict[int, tuple[str, ...]] = {
    NYU40_ID["chair"]: ("sit",), NYU40_ID["sofa"]: ("sit", "lie"),
    NYU40_ID["bed"]: ("sit", "lie"), NYU40_ID["toilet"]: ("sit",),
}


@dataclass(frozen=True)
class Support:
    """A horizontal rectangle to sit or lie on. `centre` `(2,)`, `axes` `(2, 2)` rows: the
    lateral unit axis u and the depth axis v (v = `facing` for seats, the way a seated person
    looks), `half` `(2,)` half extents along u and v, `height` m above the floor. `source`:
    "meta" or "raycast"."""

    instance_id: int
    label: str
    action: str
    height: float
    centre: np.ndarray
    axes: np.ndarray
    half: np.ndarray
    source: str = "meta"

    @property
    def facing(self) -> np.ndarray:
        return self.axes[1]

    def corners(self) -> np.ndarray:
        """`(4, 2)` corners, counter-clockwise from (-u, -v)."""
        s = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float) * self.half
        return self.centre + s @ self.axes

    def to_local(self, xy: np.ndarray) -> np.ndarray:
        """Coordinates `(..., 2)` along (u, v) of scene points `(..., 2)` from the centre."""
        return (np.asarray(xy, float) - self.centre) @ self.axes.T

    def to_scene(self, uv: np.ndarray) -> np.ndarray:
        return self.centre + np.asarray(uv, float) @ self.axes

    def turned(self, quarters: int) -> Support:
        """The same rectangle sat on from another edge: the facing turned counter-clockwise by
        `quarters` x 90 degrees (a bed is sat on from its sides as well as its foot end)."""
        v = self.facing
        for _ in range(quarters % 4):
            v = np.array([-v[1], v[0]])
        half = self.half[::-1] if quarters % 2 else self.half
        return replace(self, axes=np.stack([np.array([v[1], -v[0]]), v]), half=half.copy())

    def contains(self, xy: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """`(N,)` bool: points `(N, 2)` inside the rectangle grown by `margin`."""
        return np.all(np.abs(self.to_local(np.atleast_2d(xy))) <= self.half + margin, axis=-1)


def _from_record(instance_id: int, label: str, rec: Mapping[str, Any]) -> Support | None:
    corners = np.asarray(rec.get("corners", []), float)
    facing = np.asarray(rec.get("facing", [0.0, 0.0]), float)[:2]
    if corners.shape != (4, 2) or np.linalg.norm(facing) < 1e-9:
        return None
    return from_corners(instance_id, label, str(rec["action"]), float(rec["height"]), corners,
                        facing)


def from_corners(instance_id: int, label: str, action: str, height: float, corners: np.ndarray,
                 facing: np.ndarray) -> Support:
    """The `Support` of rectangle `corners` `(4, 2)` sat on facing `facing` `(2,)` (non-zero;
    normalised here): u = the seated person's right, v = the facing."""
    v = facing / np.linalg.norm(facing)
    u = np.array([v[1], -v[0]])  # to the seated person's right
    axes = np.stack([u, v])
    centre = corners.mean(0)
    half = np.abs((corners - centre) @ axes.T).max(0)
    return Support(instance_id, label, action, height, centre, axes, half, "meta")


def meta_supports(scene: Scene) -> list[Support] | None:
    """The layout records' supports, or None when the scene has no layout records."""
    objects = (scene.meta or {}).get("objects")
    if not isinstance(objects, Mapping):
        return None
    out = []
    for key, obj in objects.items():
        for rec in obj.get("supports") or []:
            sup = _from_record(int(key), str(obj.get("label", "")), rec)
            if sup is not None:
                out.append(sup)
    return out


def _free_side(scene: Scene, inst: Instance, grid: OccupancyGrid | None) -> np.ndarray:
    """Unit `(2,)` box axis direction with the most free floor in a 0.6 m strip beyond it."""
    box = inst.obb
    axes = box.rotation[:2, :2].T
    best, best_free = axes[1], -1.0
    for k in (0, 1):
        for sign in (1.0, -1.0):
            normal, lateral = sign * axes[k], axes[1 - k]
            if grid is None:
                return normal
            out = box.extents[k] / 2 + np.arange(0.1, 0.7, 0.1)
            along = np.linspace(-0.4, 0.4, 9) * box.extents[1 - k]
            pts = box.centre[:2] + out[:, None, None] * normal + along[None, :, None] * lateral
            free = float(grid.is_free(pts.reshape(-1, 2)).mean())
            if free > best_free + 1e-9:
                best, best_free = normal, free
    return best


def estimate_supports(scene: Scene, instance_id: int, *, spacing: float = 0.03,
                      min_height: float = 0.25, max_height: float = 0.9, band: float = 0.02,
                      min_area: float = 0.05, grid: OccupancyGrid | None = None
                      ) -> list[Support]:
    """Supports of one instance by ray casting (module docstring); [] when no band of upward
    hits covers `min_area` m^2. Actions follow `SUPPORT_CLASSES` (sit for other classes)."""
    inst = scene.instance(instance_id)
    box = inst.obb
    axes = box.rotation[:2, :2].T  # rows: the box's x and y axes
    n = np.maximum(np.ceil(box.extents[:2] / spacing).astype(int), 1)
    cell = box.extents[:2] / n  # at most `spacing`
    gx, gy = (((np.arange(k) + 0.5) / k - 0.5) * e for k, e in zip(n, box.extents[:2],
                                                                    strict=True))
    uv = np.stack(np.meshgrid(gx, gy, indexing="ij"), -1).reshape(-1, 2)
    xy = box.centre[:2] + uv @ axes
    top = float(inst.aabb[1, 2]) + 0.05
    hits = scene.query.cast(np.c_[xy, np.full(len(xy), top)],
                            np.tile([0.0, 0.0, -1.0], (len(xy), 1)))
    face = np.where(hits.hit, hits.face, 0)
    mine = hits.hit & (scene.face_instance[face] == instance_id)
    up = np.asarray(scene.mesh.face_normals)[face, 2] > 0.8
    z = top - hits.distance
    ok = mine & up & (z >= min_height) & (z <= max_height)
    if not ok.any():
        return []
    edges = np.arange(min_height, max_height + band, band)
    counts, _ = np.histogram(z[ok], edges)
    k = int(np.argmax(counts + np.r_[counts[1:], 0] + np.r_[0, counts[:-1]]))  # 3-bin window
    near = ok & (np.abs(z - (edges[k] + band / 2)) <= 1.5 * band)
    if near.sum() * np.prod(cell) < min_area:
        return []
    height = float(np.median(z[near]))
    seat = near & (np.abs(z - height) <= band)
    # facing: away from the mean of hits well above the seat (a backrest), if any
    back = mine & (z > height + 0.15)
    if back.sum() * np.prod(cell) >= 0.01:
        away = uv[seat].mean(0) - uv[back].mean(0)  # in box coordinates
        k_v = int(np.argmax(np.abs(away)))
        v = axes[k_v] * np.sign(away[k_v])
    else:
        v = _free_side(scene, inst, grid)
        k_v = int(np.argmax(np.abs(axes @ v)))  # v is one of the box axes (up to sign)
    u = np.array([v[1], -v[0]])
    out = []
    for action in SUPPORT_CLASSES.get(inst.nyu40, ("sit",)):
        # a bed or sofa is lain on with its bedding: pillows and duvet up to 0.15 m higher
        on = ok & (z >= height - band) & (z <= height + 0.15) if action == "lie" else seat
        lo, hi = uv[on].min(0) - cell / 2, uv[on].max(0) + cell / 2
        half_box = (hi - lo) / 2
        # hits fill a round seat's bounding square only partly: shrink it towards the disc
        fill = min(1.0, on.sum() * np.prod(cell) / max(float(np.prod(hi - lo)), 1e-9))
        half_box = half_box * (np.sqrt(fill) if fill < 0.85 else 1.0)
        out.append(Support(instance_id, inst.label, action, height,
                           box.centre[:2] + ((lo + hi) / 2) @ axes, np.stack([u, v]),
                           np.array([half_box[1 - k_v], half_box[k_v]]), "raycast"))
    return out


def scene_supports(scene: Scene, action: str | None = None, *,
                   grid: OccupancyGrid | None = None) -> list[Support]:
    """Every support of `scene` (for `action` "sit" or "lie" when given): the layout records
    when the scene has them, else ray-cast estimates for instances of `SUPPORT_CLASSES`."""
    found = meta_supports(scene)
    if found is None:
        found = [s for inst in scene.instances if inst.nyu40 in SUPPORT_CLASSES
                 for s in estimate_supports(scene, inst.id, grid=grid)]
    return [s for s in found if action is None or s.action == action]


def free_support(rng: np.random.Generator, here: np.ndarray, action: str) -> Support:
    """A free-standing seat (0.38-0.55 m, `action` "sit") or bed (0.4-0.6 m, "lie") 1.5-3 m
    from `here` `(2,)`, its facing turned roughly back towards `here` (seeded)."""
    ang = rng.uniform(-math.pi, math.pi)
    centre = here + rng.uniform(1.5, 3.0) * np.array([math.cos(ang), math.sin(ang)])
    yaw = ang + math.pi + rng.uniform(-0.6, 0.6)  # the facing looks back toward the start
    v = np.array([math.cos(yaw), math.sin(yaw)])
    u = np.array([v[1], -v[0]])
    if action == "sit":
        half = np.array([rng.uniform(0.2, 0.5), rng.uniform(0.2, 0.28)])
        return Support(0, "chair", "sit", float(rng.uniform(0.38, 0.55)), centre,
                       np.stack([u, v]), half)
    half = np.array([rng.uniform(0.45, 0.8), rng.uniform(0.95, 1.05)])
    return Support(1, "bed", "lie", float(rng.uniform(0.4, 0.6)), centre, np.stack([u, v]), half)
