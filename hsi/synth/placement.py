"""The geometry of `hsi.synth.align`: the prepared scene, rigid placements and proposals.

A proposal draws one random placement of a motion for a target (module docstring of
`hsi.synth.align` for the rules) and returns the `(4, 4)` transform, or None with the reason
when the target cannot take the motion (a seat at the wrong height).
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from hsi.scoring import body_proxy as body
from hsi.synth.segments import body_axis, facing, leg_length
from hsi.synth.supports import Support, scene_supports
from msq.skeleton import FEET
from scenes.labels import NYU40_ID
from scenes.navigation import NavigationConfig, OccupancyGrid
from scenes.scene import Scene

if TYPE_CHECKING:
    from hsi.synth.config import AlignConfig


# -- the prepared scene ------------------------------------------------------------------------
@dataclass(eq=False)
class AlignScene:
    """What the checks need of a scene, built once: dense points `xyz` `(N, 3)` with their
    instance ids `(N,)` and a k-d tree, the occupancy grid, and the supports."""

    scene: Scene
    xyz: np.ndarray
    instance: np.ndarray
    tree: cKDTree
    grid: OccupancyGrid
    supports: list[Support]
    spacing: float
    shapes: dict[tuple[float, ...], tuple[bool, bool]] = field(default_factory=dict)


_PREPARED: weakref.WeakKeyDictionary[Scene, dict[float, AlignScene]] = weakref.WeakKeyDictionary()


def prepare_scene(scene: Scene, spacing: float = 0.04) -> AlignScene:
    """The `AlignScene` of `scene` with points `spacing` m apart on average (cached per scene
    object and spacing)."""
    cache = _PREPARED.setdefault(scene, {})
    if spacing in cache:
        return cache[spacing]
    floor_ids = [i.id for i in scene.instances if i.nyu40 == NYU40_ID["floor"]]
    faces = np.flatnonzero(~np.isin(scene.face_instance, floor_ids))
    mesh = scene.mesh.submesh([faces], append=True, repair=False)
    n = max(1000, int(mesh.area / spacing**2))
    xyz, face = trimesh.sample.sample_surface(mesh, n, seed=0)
    grid = OccupancyGrid.from_scene(scene, config=NavigationConfig())
    prepared = AlignScene(scene, np.asarray(xyz, np.float64), scene.face_instance[faces[face]],
                          cKDTree(xyz), grid, scene_supports(scene, grid=grid),
                          spacing)
    cache[spacing] = prepared
    return prepared


# -- geometry ----------------------------------------------------------------------------------
def yaw_transform(yaw: float, translation: np.ndarray) -> np.ndarray:
    """`(4, 4)`: rotate by `yaw` (radians, counter-clockwise) about z, then translate `(3,)`."""
    c, s = math.cos(yaw), math.sin(yaw)
    out = np.eye(4)
    out[:2, :2] = [[c, -s], [s, c]]
    out[:3, 3] = translation
    return out


def apply_transform(transform: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """Joints `(T, 22, 3)` moved by the rigid `(4, 4)` transform."""
    return np.asarray(joints, np.float64) @ transform[:3, :3].T + transform[:3, 3]


def _angle(v: np.ndarray) -> float:
    return math.atan2(float(v[1]), float(v[0]))


def _rotz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def floor_bound(joints: np.ndarray) -> bool:
    """Whether some frame stands on its feet (pelvis above 0.92 leg lengths over the lowest
    foot joint): such a take keeps its height in a scene."""
    h = joints[:, 0, 2] - joints[:, list(FEET), 2].min(axis=1)
    return bool((h > 0.92 * leg_length(joints)).any())


# -- proposals: one random placement per call, or (None, reason) ---------------------------------
def wanted_dz(pose: np.ndarray, action: str, height: float, cfg: AlignConfig) -> float:
    """Vertical shift that rests the anchor pose `(22, 3)` on a surface at `height`: the hip
    joints `sit_hip_height` above a seat, the lowest trunk joint (pelvis .. neck)
    `lie_back_height` above a bed (the conventions of `hsi.synth.sit` and `hsi.synth.lie`)."""
    if action == "lie":
        return height + cfg.lie_back_height - float(pose[[0, 3, 6, 9, 12], 2].min())
    return height + cfg.sit_hip_height - float(pose[[1, 2], 2].mean())


def lift(j: np.ndarray, wanted: float, keep_height: bool, cfg: AlignConfig,
          seated: bool = True) -> float | None:
    """The vertical shift closest to `wanted` that keeps every foot joint above the floor, a
    floor-bound take where it is and a `seated` take's feet no more than `max_lift` above the
    floor (a lying body is on the surface, legs included); None when it misses `wanted` by more
    than `height_tolerance`."""
    lo = -float(j[:, list(FEET), 2].min())
    dz = lo if keep_height else max(wanted, lo)
    if seated and not keep_height:
        dz = min(dz, lo + cfg.max_lift)
    return dz if abs(dz - wanted) <= cfg.height_tolerance else None


def seat_shape(ctx: AlignScene, sup: Support) -> tuple[bool, bool]:
    """(closed front, backrest) of a seat edge, by casting rays horizontally (cached per
    support edge). Closed front (a sofa, a bed: the lower legs must stay in front of it): rays
    from 0.3 m out towards the front edge, on a 1 cm lateral grid at three heights below the
    seat, more than 60 % meet the support within 0.15 m behind the edge (a chair's or a stool's
    legs fill a fifth to a third). Backrest: rays from the seat's middle backwards at 0.2 and
    0.3 m above it, more than half meet the support within 0.1 m beyond the back edge."""
    key = (sup.instance_id, *np.round(sup.facing, 3))
    if key in ctx.shapes:
        return ctx.shapes[key]
    u = np.arange(-sup.half[0] + 0.01, sup.half[0] - 0.005, 0.01)

    def share(v0: float, zs: np.ndarray, direction: np.ndarray, reach: float) -> float:
        uu, zz = np.meshgrid(u, zs)
        xy = sup.to_scene(np.c_[uu.ravel(), np.full(uu.size, v0)])
        hits = ctx.scene.query.cast(np.c_[xy, zz.ravel()],
                                    np.tile([*direction, 0.0], (len(xy), 1)))
        face = np.where(hits.hit, hits.face, 0)
        mine = hits.hit & (ctx.scene.face_instance[face] == sup.instance_id)
        return float((mine & (hits.distance <= reach)).mean())

    front = share(sup.half[1] + 0.3, np.linspace(0.15, max(sup.height - 0.1, 0.16), 3),
                  -sup.facing, 0.45) > 0.6
    back = share(0.0, sup.height + np.array([0.2, 0.3]), -sup.facing, sup.half[1] + 0.1) > 0.5
    ctx.shapes[key] = (front, back)
    return front, back


def propose_seat(j: np.ndarray, anchor: int, sup: Support, rng: np.random.Generator,
                  cfg: AlignConfig, keep_height: bool, shape: tuple[bool, bool],
                  ) -> tuple[np.ndarray | None, str]:
    jitter = math.radians(rng.uniform(-cfg.yaw_jitter_deg, cfg.yaw_jitter_deg))
    yaw = _angle(sup.facing) - _angle(facing(j[anchor:anchor + 1])[0]) + jitter
    a = j[anchor] @ _rotz(yaw).T  # the anchor pose, rotated, pelvis-relative below
    rel = (a - a[0])[:, :2] @ sup.axes.T  # (u, v) offsets of every joint from the pelvis
    solid, back = shape
    lo = -sup.half[1] + (cfg.back_margin if back else 0.0)
    hi = sup.half[1] - 0.02  # a perch on the front edge is still a seat
    if lo > hi:
        lo = hi = 0.0
    if rng.random() < cfg.explore:  # anywhere along the depth: real takes perch or lounge
        v = rng.uniform(lo, hi)
    else:  # as deep as leaves the knees just behind the front edge ...
        v = sup.half[1] - cfg.knee_margin - float(rel[[4, 5], 1].max())
        if solid:  # ... but with the shins and feet clear of a closed front
            v = max(v, sup.half[1] + 0.07 - float(rel[[7, 8, 10, 11], 1].min()))
        v = min(max(v, lo), hi) + rng.uniform(-cfg.offset_jitter, cfg.offset_jitter)
    u_span = max(sup.half[0] - cfg.side_margin, 0.0)
    u = rng.uniform(-u_span, u_span)
    xy = sup.to_scene(np.array([u, v]))
    dz = lift(j, wanted_dz(j[anchor], "sit", sup.height, cfg), keep_height, cfg)
    if dz is None:
        return None, "seat height"
    return yaw_transform(yaw, np.array([*(xy - a[0, :2]), dz])), ""


def propose_lie(j: np.ndarray, anchor: int, sup: Support, rng: np.random.Generator,
                 cfg: AlignConfig, keep_height: bool) -> tuple[np.ndarray | None, str]:
    # the head end: the back of a bed-like surface (deeper than wide), else either end
    if sup.half[1] >= sup.half[0]:
        k_long, head = 1, -sup.axes[1]
    else:
        k_long, head = 0, sup.axes[0] * (1.0 if rng.random() < 0.5 else -1.0)
    jitter = math.radians(rng.uniform(-cfg.lie_yaw_jitter_deg, cfg.lie_yaw_jitter_deg))
    yaw = _angle(head) - _angle(body_axis(j[anchor:anchor + 1])[0]) + jitter
    rot = j @ _rotz(yaw).T
    a = rot[anchor]
    # the whole clip lies still-ish: keep every frame's head and hands inside the head end
    along = (rot - a[0])[..., :2] @ head
    head_reach = float(along.max()) + body.MAX_RADIUS + 0.08  # hand capsules pass the wrists
    s = sup.half[k_long] - cfg.head_margin - head_reach  # pelvis along the head direction
    lateral = sup.axes[1 - k_long]
    span = max(sup.half[1 - k_long] - 0.25, 0.0)
    xy = sup.centre + s * head + rng.uniform(-span, span) * lateral
    dz = lift(j, wanted_dz(j[anchor], "lie", sup.height, cfg), keep_height, cfg, False)
    if dz is None:
        return None, "surface height"
    return yaw_transform(yaw, np.array([*(xy - a[0, :2]), dz])), ""


def propose_walk(j: np.ndarray, anchor: int, scene: Scene, target: int,
                  rng: np.random.Generator, cfg: AlignConfig) -> tuple[np.ndarray | None, str]:
    box = scene.instance(target).obb
    axes = box.rotation[:2, :2].T
    lengths = np.array([box.extents[1], box.extents[1], box.extents[0], box.extents[0]])
    side = int(rng.choice(4, p=lengths / lengths.sum()))
    k, sign = side // 2, (1.0 if side % 2 == 0 else -1.0)  # sides +x, -x, +y, -y of the box
    normal, lateral = sign * axes[k], axes[1 - k]
    d = rng.uniform(*cfg.walk_distance)
    spot = (box.centre[:2] + normal * (box.extents[k] / 2 + d)
            + lateral * rng.uniform(-0.4, 0.4) * box.extents[1 - k])
    jitter = math.radians(rng.uniform(-cfg.walk_yaw_jitter_deg, cfg.walk_yaw_jitter_deg))
    yaw = _angle(-normal) - _angle(facing(j[anchor:anchor + 1])[0]) + jitter
    a = j[anchor] @ _rotz(yaw).T
    return yaw_transform(yaw, np.array([*(spot - a[0, :2]), 0.0])), ""
