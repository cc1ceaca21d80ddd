"""Approach poses: where a body stands (or turns to sit) to reach an object, and the yaw helpers.

Yaw convention: yaw is the body's heading about +z, counter-clockwise, with yaw 0 facing +y (the
project's canonical motion frame); the facing direction is `heading(yaw) = (-sin yaw, cos yaw)`.
Objects placed by a layout have their front along their local +y, i.e. `heading(object_yaw)`.

Poses are chosen on a `scenes.navigation.OccupancyGrid` (this module sits above navigation and
imports it; navigation imports nothing from here).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from scenes.navigation import NavigationConfig, NavigationError, NoPathError, OccupancyGrid

if TYPE_CHECKING:
    from scenes.scene import Scene


# -- yaw helpers ------------------------------------------------------------------------------
def heading(yaw: float | np.ndarray) -> np.ndarray:
    """Facing direction(s) `(..., 2)` of yaw (0 = +y, counter-clockwise)."""
    yaw = np.asarray(yaw, dtype=np.float64)
    return np.stack([-np.sin(yaw), np.cos(yaw)], axis=-1)


def yaw_of(direction: np.ndarray) -> float:
    """The yaw whose heading is the xy `direction` (2,)."""
    return float(np.arctan2(-direction[0], direction[1]))


# -- approach poses ---------------------------------------------------------------------------
def _record(scene: Scene, instance_id: int) -> Mapping[str, Any]:
    """`scene.meta["objects"][str(instance_id)]`, as `scenes.layout.build_scene` writes it."""
    objects = (scene.meta or {}).get("objects")
    rec = objects.get(str(instance_id)) if isinstance(objects, Mapping) else None
    return rec if isinstance(rec, Mapping) else {}


def _unit(vec: Any) -> np.ndarray | None:
    vec = np.asarray(vec, dtype=np.float64).reshape(-1)[:2]
    norm = float(np.linalg.norm(vec)) if vec.size == 2 else 0.0
    return vec / norm if norm > 0 else None


def object_front(scene: Scene, instance_id: int) -> np.ndarray | None:
    """The object's front direction `(2,)` from its layout record `scene.meta["objects"][id]`:
    "front" (xy), else `footprint.yaw_rad`, else "yaw" (degrees); a layout object's front is
    its local +y, so yaw gives `heading(yaw)`. None for scans and meshes without a layout."""
    rec = _record(scene, instance_id)
    footprint = rec.get("footprint")
    if "front" in rec:
        return _unit(rec["front"])
    if isinstance(footprint, Mapping) and "yaw_rad" in footprint:
        return _unit(heading(float(footprint["yaw_rad"])))
    return _unit(heading(math.radians(float(rec["yaw"])))) if "yaw" in rec else None


def _seats(scene: Scene, instance_id: int) -> list[tuple[np.ndarray, ...]]:
    """Per "sit" support of the layout record: (front-edge middle (2,), seated facing (2,),
    half the front edge's length, seat centre (2,))."""
    out = []
    for sup in _record(scene, instance_id).get("supports") or []:
        facing = _unit(sup.get("facing", [])) if isinstance(sup, Mapping) else None
        if facing is None or sup.get("action") != "sit" or "corners" not in sup:
            continue
        corners = np.asarray(sup["corners"], dtype=np.float64)[:, :2]
        edge = corners[np.argsort(corners @ facing)[-2:]]  # the two corners most to the front
        half = np.linalg.norm(edge[0] - edge[1]) / 2
        out.append((edge.mean(0), facing, half, corners.mean(0)))
    return out


def approach_pose(scene: Scene, instance_id: int, mode: str = "stand",
                  grid: OccupancyGrid | None = None, *, config: NavigationConfig | None = None,
                  start_xy: np.ndarray | None = None, search: float = 1.0
                  ) -> tuple[np.ndarray, float]:
    """Where to stand to reach an object: `(position_xy (2,), yaw)`, the yaw facing the object's
    OBB centre ("stand") or the seat's centre ("sit"), module docstring convention.

    Candidates in preference order, the first free one wins. "stand": `stand_distance` m (then
    -0.1, +0.1) out from an OBB side, at its middle, then along it; the front side first
    (`object_front`), then by the free floor in a 1 m strip along the side. "sit":
    `sit_distance` m (then +0.1) in front of a seat's front edge (the layout's "sit" supports;
    without them the OBB's front, or its side with the most free floor), the spot from which the
    body turns by pi (to `yaw + pi`) and sits. When all are blocked (a chair tucked under a
    table), the free cell nearest to the first candidate within `search` m. With `start_xy`,
    only spots reachable from it count. `NavigationError` when nothing is free."""
    if mode not in ("stand", "sit"):
        raise ValueError(f"mode must be 'stand' or 'sit', got {mode!r}")
    cfg = config or NavigationConfig()
    grid = grid or OccupancyGrid.from_scene(scene, config=cfg)
    inst = scene.instance(instance_id)
    box = inst.obb
    centre, half = box.centre[:2], box.extents[:2] / 2
    axes = box.rotation[:2, :2].T  # rows: the box's x and y axes in the scene
    front = object_front(scene, instance_id)
    if start_xy is not None and not grid.is_free(np.asarray(start_xy, np.float64)[None, :2])[0]:
        raise NoPathError(f"the start {tuple(np.round(start_xy, 2))} is blocked", blocked="start")
    region = grid.region_of(start_xy) if start_xy is not None else grid.free

    def free_area(side: tuple) -> float:
        normal, depth, lateral, width = side
        out = depth + np.arange(0.05, 1.0, 0.1)
        along = np.arange(-width, width, grid.resolution) + grid.resolution / 2
        strip = centre + out[:, None, None] * normal + along[None, :, None] * lateral
        return float(grid.is_free(strip.reshape(-1, 2)).sum())

    # (normal, depth to the side, lateral axis, half width) of the 4 OBB sides, best first
    sides = [(sign * axes[k], half[k], axes[1 - k], half[1 - k]) for k in (0, 1)
             for sign in (1.0, -1.0)]
    sides.sort(key=lambda sd: (-round(float(sd[0] @ front), 6) if front is not None else 0.0,
                               -free_area(sd)))
    spots: list[tuple[np.ndarray, np.ndarray]] = []  # (position, what to face)
    if mode == "stand":
        d0 = cfg.stand_distance
        for normal, depth, lateral, width in sides:
            spots += [(centre + normal * (depth + d) + lateral * (f * width), centre)
                      for d in (d0, d0 - 0.1, d0 + 0.1)
                      for f in (0.0, 0.25, -0.25, 0.5, -0.5, 0.75, -0.75)]
    else:
        normal, depth, lateral, width = sides[0]
        seats = _seats(scene, instance_id) or [(centre + normal * depth, normal, width, centre)]
        for mid, facing, width, seat in seats:
            lateral = np.array([-facing[1], facing[0]])
            reach = max(0.0, float(((box.corners()[:, :2] - mid) @ facing).max()))
            spots += [(mid + facing * (reach + d) + lateral * (f * width), seat)
                      for d in (cfg.sit_distance, cfg.sit_distance + 0.1) for f in (0.0, 0.5, -0.5)]
    for xy, target in spots:
        iy, ix = grid.cell_of(xy)
        if 0 <= iy < grid.shape[0] and 0 <= ix < grid.shape[1] and region[iy, ix]:
            return xy, yaw_of(target - xy)
    cells = np.argwhere(region)
    if len(cells):
        xy_all = grid.centre_of(cells)
        dist = np.linalg.norm(xy_all - spots[0][0], axis=1)
        k = int(np.argmin(dist))
        if dist[k] <= search:
            return xy_all[k], yaw_of(spots[0][1] - xy_all[k])
    raise NavigationError(f"no free {mode} spot within {search} m of instance {instance_id} "
                          f"({inst.label})" + (" reachable from the start" if start_xy is not None
                                               else ""))
