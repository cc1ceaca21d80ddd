"""Place a motion in a scene next to a target object (HUMANISE's alignment), check it, retry.

`align_motion(motion, action, scene, rng)` picks a target (a sit/lie support for "sit",
"stand up" and "lie", see `hsi.synth.supports`; any object for "walk"), rotates the motion about
z and translates it so the anchor frame's pelvis (`hsi.scoring.scorer.anchor_frame`: the first frame
for "stand up", else the last) lands on the target's affordance region:
- sit / stand up: facing out of the seat's front; the hip joints `sit_hip_height` above the
  seat, the pelvis as far back as leaves the knees `knee_margin` behind the front edge (and the
  shins clear of a closed front), or with probability `explore` anywhere along the depth, at a
  random lateral offset at least `side_margin` inside the sides (a bed is sat on from its foot
  end or either long side; the proposals live in `hsi.synth.placement`);
- lie: pelvis -> head along the surface's long axis (towards the headboard, the back of a bed),
  the head `head_margin` inside the head end, the lowest trunk joint `lie_back_height` above
  the surface;
- walk: the anchor pelvis `walk_distance` out from a side of the object's footprint, facing it.
A yaw jitter and an offset jitter vary each try. A take whose feet carry it somewhere
("floor-bound": some frame stands, the pelvis above 0.92 leg lengths over the lowest foot) is
never moved vertically, so a seat must match the take's own seated hip height within
`height_tolerance`; a take that never stands (seated or lying throughout) is lifted onto the
surface, by at most `max_lift` above its own floor.

Checks, on frames subsampled to `check_fps` and dense surface points (`point_spacing`, every
instance but the floor): the pelvis stays over the scene's floor, frames away from the anchor
stand on free floor (occupancy grid), no scene point lies deeper than `max_penetration` inside
the body proxy (points of the support surface itself up to `max_support_penetration`), the feet
stay above the floor; then `hsi.scoring.scorer.score` over the whole clip: `non_collision` at least
`min_non_collision` and the goal distance at the anchor at most `max_goal_distance` (contact;
`max_walk_goal_distance` for walk-to). Thresholds: configs/synth/align.yaml (`AlignConfig`).
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from hsi.scoring import body_proxy as body
from hsi.scoring import scorer as scoring
from hsi.synth import placement as geo
from hsi.synth.config import AlignConfig
from hsi.synth.placement import AlignScene, apply_transform, floor_bound
from hsi.synth.supports import Support
from msq.motion import Motion
from msq.skeleton import FEET
from scenes.labels import NYU40_ID
from scenes.scene import Scene

ACTIONS = ("walk", "sit", "stand up", "lie")
_ALIASES = {"walk to": "walk", "stand_up": "stand up", "standup": "stand up", "get up": "stand up",
            "sit down": "sit", "lie down": "lie"}
_STRUCTURE = {NYU40_ID["wall"], NYU40_ID["floor"], NYU40_ID["ceiling"]}


@dataclass
class Placement:
    """An accepted alignment: `transform` `(4, 4)` (rotation about z, then translation) maps
    the input motion's frame to the scene's; `motion` is the placed Motion; `scores` the
    `hsi.scoring.scorer` figures plus this module's checks; `tries` how many placements were
    drawn."""

    transform: np.ndarray
    motion: Motion
    action: str
    target_id: int
    target_label: str
    anchor: int
    scores: dict[str, float]
    tries: int
    support: Support | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable summary (no joints)."""
        return {"transform": np.round(self.transform, 6).tolist(), "action": self.action,
                "target_id": self.target_id, "target_label": self.target_label,
                "anchor": self.anchor, "tries": self.tries,
                "scores": {k: round(float(v), 6) for k, v in self.scores.items()}}


def prepare_scene(scene: Scene, config: AlignConfig | None = None) -> AlignScene:
    """`hsi.synth.placement.prepare_scene` at the config's point spacing (cached)."""
    return geo.prepare_scene(scene, (config or AlignConfig()).point_spacing)


# -- checks -----------------------------------------------------------------------------------
def _support_points(ctx: AlignScene, sup: Support | None, cfg: AlignConfig) -> np.ndarray:
    """`(N,)` bool: points of the support surface (its instance, inside its rectangle grown by
    0.1 m (a round seat's rim, a cushion's edge), within the action's band above its height)."""
    mask = np.zeros(len(ctx.xyz), bool)
    if sup is None:
        return mask
    sel = np.flatnonzero(ctx.instance == sup.instance_id)
    top = cfg.support_band[1] if sup.action == "lie" else cfg.support_band[0]
    z = ctx.xyz[sel, 2]
    ok = sup.contains(ctx.xyz[sel, :2], 0.1) & (z >= sup.height - 0.05) & (z <= sup.height + top)
    mask[sel[ok]] = True
    return mask


def _check(placed: np.ndarray, frames: np.ndarray, anchor: int, ctx: AlignScene,
           target: int, sup: Support | None, cfg: AlignConfig) -> str:
    """'' when the subsampled frames pass the fast checks, else the reason."""
    pelvis = placed[frames, 0]
    under = ctx.scene.query.floor_height(pelvis[:, :2], max_z=pelvis[:, 2] + 0.1)
    if np.isnan(under).any():
        return "outside the room"
    far = np.linalg.norm(pelvis[:, :2] - placed[anchor, 0, :2], axis=1) > cfg.approach_clearance
    if far.any() and not ctx.grid.is_free(pelvis[far, :2]).all():
        return "approach blocked"
    if placed[:, list(FEET), 2].min() < -cfg.max_floor_penetration:
        return "below the floor"
    support = _support_points(ctx, sup, cfg)
    # only points inside the body matter here (cutoff 0 keeps the search balls small); the
    # frames around the anchor first, where most rejected placements collide
    order = frames[np.argsort(np.abs(frames - anchor), kind="stable")]
    for chunk in np.array_split(order, [max(1, len(order) // 3)]):
        _, point, sd = body.near_pairs(placed[chunk], ctx.xyz, 0.0, tree=ctx.tree)
        on_support = support[point]
        if (sd[~on_support] > cfg.max_penetration).any():
            return "collision"
        if (sd[on_support] > cfg.max_support_penetration).any():
            return "sinks into the support"
    return ""


def _targets(ctx: AlignScene, action: str, target: int | str | Support | None,
             ) -> list[tuple[int, Support | None]]:
    if isinstance(target, Support):
        return [(target.instance_id, target)]
    if action == "walk":
        ids = [i.id for i in ctx.scene.instances if i.nyu40 not in _STRUCTURE]
        found: list[tuple[int, Support | None]] = [(i, None) for i in ids]
    else:
        kind = "sit" if action == "stand up" else action
        found = [(s.instance_id, s) for s in ctx.supports if s.action == kind]
    if isinstance(target, str):
        ids = {i.id for i in ctx.scene.instances_by_label(target)}
        found = [f for f in found if f[0] in ids]
    elif target is not None:
        found = [f for f in found if f[0] == int(target)]
    return found


def normalise_action(action: str) -> str:
    """One of `ACTIONS` from a spelling like "stand_up", "get up", "walk to"."""
    key = action.strip().lower().replace("-", " ")
    key = _ALIASES.get(key, key)
    if key not in ACTIONS:
        raise ValueError(f"action must be one of {ACTIONS}, got {action!r}")
    return key


def align_motion(motion: Motion, action: str, scene: Scene | AlignScene,
                 rng: np.random.Generator | int | None = None,
                 target: int | str | Support | None = None, tries: int | None = None,
                 config: AlignConfig | None = None, *, reasons: Counter | None = None,
                 ) -> Placement | None:
    """Place `motion` (joints `(T, 22, 3)`, any placement) for `action` ("walk", "sit", "stand
    up", "lie") in `scene` next to `target` (an instance id, a label, a `Support`, or None: a
    random suitable one); None when `tries` placements all fail. Rejection reasons are counted
    into `reasons` when given (module docstring for the rule and the checks)."""
    cfg = config or AlignConfig()
    action = normalise_action(action)
    rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    ctx = scene if isinstance(scene, AlignScene) else prepare_scene(scene, cfg)
    reasons = reasons if reasons is not None else Counter()
    j = np.asarray(motion.joints, np.float64)
    anchor = scoring.anchor_frame(action, len(j))
    keep_height = floor_bound(j)
    candidates = _targets(ctx, action, target)
    if action != "walk":  # only surfaces the take can rest on (`placement.lift`) can work
        kind = "lie" if action == "lie" else "sit"
        candidates = [c for c in candidates if geo.lift(
            j, geo.wanted_dz(j[anchor], kind, c[1].height, cfg), keep_height, cfg,
            kind == "sit") is not None]
    if not candidates:
        reasons["no target"] += 1
        return None
    step = max(1, round(motion.fps / cfg.check_fps))
    frames = np.unique(np.r_[np.arange(0, len(j), step), anchor])
    for attempt in range(1, (tries or cfg.tries) + 1):
        inst_id, sup = candidates[int(rng.integers(len(candidates)))]
        if action == "walk":
            transform, why = geo.propose_walk(j, anchor, ctx.scene, inst_id, rng, cfg)
        elif action == "lie":
            transform, why = geo.propose_lie(j, anchor, sup, rng, cfg, keep_height)
        else:
            if ctx.scene.instance(inst_id).nyu40 == NYU40_ID["bed"]:  # foot end or a side
                sup = sup.turned(int(rng.choice([0, 1, 3])))
            transform, why = geo.propose_seat(j, anchor, sup, rng, cfg, keep_height,
                                              geo.seat_shape(ctx, sup))
        if transform is None:
            reasons[why] += 1
            continue
        placed = apply_transform(transform, j)
        why = _check(placed, frames, anchor, ctx, inst_id, sup, cfg)
        if why:
            reasons[why] += 1
            continue
        scores = _score(placed, motion.fps, ctx, inst_id, action, cfg)
        limit = cfg.max_walk_goal_distance if action == "walk" else cfg.max_goal_distance
        if scores["non_collision"] < cfg.min_non_collision:
            reasons["non-collision"] += 1
            continue
        if not scores["goal_distance"] <= limit:
            reasons["goal distance"] += 1
            continue
        label = ctx.scene.instance(inst_id).label
        meta = dict(motion.meta, placement={"scene": ctx.scene.name, "action": action,
                                            "target_id": inst_id, "target_label": label,
                                            "transform": np.round(transform, 6).tolist()})
        placed_motion = Motion(placed.astype(np.float32), motion.fps, motion.text, meta)
        return Placement(transform, placed_motion, action, inst_id, label, anchor, scores,
                         attempt, sup)
    return None


def _score(placed: np.ndarray, fps: float, ctx: AlignScene, target: int, action: str,
           cfg: AlignConfig) -> dict[str, float]:
    """`hsi.scoring.scorer.score` over every frame against the dense points, plus the anchor
    pelvis."""
    mask = ctx.instance == target
    config = scoring.ScoreConfig(contact_threshold=cfg.contact_threshold)
    out = scoring.score(placed, ctx.xyz, mask, action, config, scene=ctx.scene, fps=fps)
    return dict(out, anchor_pelvis_z=float(placed[scoring.anchor_frame(action, len(placed)),
                                                  0, 2]))


def placement_errors(p: Placement, scene: Scene, config: AlignConfig | None = None,
                     ) -> dict[str, float]:
    """How far an accepted placement's anchor pose is from the rule, in metres and degrees:
    sit / stand up: `height_error` (hip joints above the seat minus `sit_hip_height`),
    `outside` (pelvis distance outside the seat rectangle) and `facing_error` (body facing vs
    the seat's); lie: `height_error` (lowest trunk joint above the surface minus
    `lie_back_height`), `outside`, `axis_error` (pelvis -> neck vs the surface's long axis);
    walk: `distance` (pelvis to the object's footprint) and `facing_error` (towards it)."""
    cfg = config or AlignConfig()
    pose = np.asarray(p.motion.joints[p.anchor], np.float64)
    f = geo.facing(pose[None])[0]

    def angle(a: np.ndarray, b: np.ndarray) -> float:
        return float(np.degrees(np.arccos(np.clip(a @ b / max(np.linalg.norm(a) *
                                                             np.linalg.norm(b), 1e-12), -1, 1))))

    if p.action == "walk":
        box = scene.instance(p.target_id).obb
        local = (pose[0, :2] - box.centre[:2]) @ box.rotation[:2, :2]
        nearest = box.centre[:2] + np.clip(local, -box.extents[:2] / 2,
                                           box.extents[:2] / 2) @ box.rotation[:2, :2].T
        return {"distance": float(np.linalg.norm(pose[0, :2] - nearest)),
                "facing_error": angle(f, nearest - pose[0, :2])}
    sup = p.support
    assert sup is not None
    uv = np.abs(sup.to_local(pose[0, :2]))
    outside = float(np.linalg.norm(np.maximum(uv - sup.half, 0.0)))
    if p.action == "lie":
        long = sup.axes[1] if sup.half[1] >= sup.half[0] else sup.axes[0]
        axis = geo.body_axis(pose[None])[0]
        return {"height_error": float(pose[[0, 3, 6, 9, 12], 2].min() - sup.height
                                      - cfg.lie_back_height),
                "outside": outside, "axis_error": min(angle(axis, long), angle(axis, -long))}
    return {"height_error": float(pose[[1, 2], 2].mean() - sup.height - cfg.sit_hip_height),
            "outside": outside, "facing_error": angle(f, sup.facing)}
