"""Swing lift, the second half of the foot contact cleanup (`msq.foot_cleanup`): after the
planted feet are pinned, a foot that still moves while it is low is a swing dragged along the
ground (or a quick re-plant). It is raised clear of the ground, smoothly, while the other foot
keeps the ground: a foot on the ground does not move, a foot that moves is in the air, and the
body never leaves the ground where it stood on it."""

from __future__ import annotations

from typing import Protocol

import numpy as np
from scipy.ndimage import maximum_filter1d, uniform_filter1d

from msq.leg_ik import two_bone_ik
from msq.skeleton import FEET, LEGS


class LiftSettings(Protocol):
    """What the lift reads of `msq.foot_cleanup.FootCleanupConfig` (kept structural, so this
    module does not import the cleanup that imports it)."""

    height: float
    lift_speed: float
    clearance: float
    lift_s: float
    sole_offset: float


def _lift_width(cfg: LiftSettings, fps: float) -> int:
    return max(1, int(round(cfg.lift_s * fps)))


def swing_need(above: np.ndarray, xy: np.ndarray, fps: float, cfg: LiftSettings
               ) -> tuple[np.ndarray, np.ndarray]:
    """How far one foot must rise `(T,)` to stop moving while low, and its horizontal speed
    `(T,)` (the faster of its joints, m/s): `above` `(T, 2)` the sole heights of its ankle and
    toe base over their support after pinning, `xy` `(T, 2, 2)` their ground positions. A step
    (t, t + 1) in which a joint is low (below `height`) at both ends and moves faster than
    `lift_speed` is a swing dragged along the ground: both of its frames need the sole at
    `height + clearance`."""
    low = above < cfg.height
    step = np.linalg.norm(np.diff(xy, axis=0), axis=-1) * fps                 # (T-1, 2)
    moving = low[1:] & low[:-1] & (step > cfg.lift_speed)
    marked = np.zeros_like(low)
    marked[1:] |= moving
    marked[:-1] |= moving
    need = np.where(marked, cfg.height + cfg.clearance - above, 0.0).max(axis=1).clip(0.0)
    speed = np.concatenate([step[:1], np.maximum(step[1:], step[:-1]), step[-1:]]).max(axis=1)
    return need, speed


def smooth_lift(need: np.ndarray, width: int) -> np.ndarray:
    """A lift `(T,)` that is never below `need` `(T,)` and rises and falls over `width` frames
    (a running maximum, then a moving average of the same width)."""
    if not need.any():
        return need
    # "nearest" at the ends: zeros beyond the motion would average the first and last frames'
    # lift below their need
    lift = uniform_filter1d(maximum_filter1d(need, 2 * width - 1, mode="constant"), width,
                            mode="nearest")
    lift[lift < 1e-9] = 0.0  # the running sums leave round-off far from any need
    return lift


def swing_lifts(out: np.ndarray, level: np.ndarray, fps: float, cfg: LiftSettings
                ) -> np.ndarray:
    """The lift `(2, T)` of each leg (`LEGS`) of pinned joints `out` `(T, 22, 3)` over support
    `level` `(T, 4)` (`msq.skeleton.FEET` order). Lifting changes no horizontal position, so a
    step that did not skate cannot start to. One rule keeps the body on the ground: in a frame
    where a foot was on the ground, one such foot is not lifted at all. Where both would be
    (the whole body sliding, not a swing), the one that keeps the ground is the slower: its
    lift is taken off there (smoothly), and it still skates (`lock_root` is the fix for a
    body that slides)."""
    width = _lift_width(cfg, fps)
    feet = [out[:, list(leg[2:])] for leg in LEGS]                          # (T, 2, 3) per leg
    soles = [f[..., 2] - cfg.sole_offset - level[:, [FEET.index(j) for j in leg[2:]]]
             for f, leg in zip(feet, LEGS, strict=True)]                       # (T, 2) per leg
    needs, speeds = zip(*(swing_need(a, f[..., :2], fps, cfg) for a, f in
                          zip(soles, feet, strict=True)), strict=True)
    down = [a.min(axis=1) < cfg.height for a in soles]  # the legs on the ground before the lift
    lifts = [smooth_lift(n, width) for n in needs]
    for _ in range(6):
        kept = [d & (lift <= 0.0) for d, lift in zip(down, lifts, strict=True)]
        conflict = (down[0] | down[1]) & ~kept[0] & ~kept[1]
        if not conflict.any():
            break
        for s in (0, 1):
            drop = conflict & down[s] & (~down[1 - s] | (speeds[s] <= speeds[1 - s]))
            # that foot keeps the ground where it is, not hovering a little above it: its
            # whole lift there is taken off, spread as smoothly as the lift
            excess = np.where(drop, lifts[s], 0.0)
            lifts[s] = (lifts[s] - smooth_lift(excess, width)).clip(0.0)
            lifts[s][lifts[s] < 1e-9] = 0.0
    return np.stack(lifts)


def lift_leg(out: np.ndarray, leg: tuple[int, int, int, int], lift: np.ndarray) -> None:
    """Raise one leg's ankle and toe base of `out` by `lift` `(T,)` (the toe keeps its offset
    from the ankle), the knee by IK from the unchanged hip."""
    hip, knee, ankle, toe = leg
    t = np.flatnonzero(lift > 0)
    goal = out[t, ankle].copy()
    goal[:, 2] += lift[t]
    offset = out[t, toe] - out[t, ankle]
    out[t, knee], out[t, ankle], _ = two_bone_ik(out[t, hip], out[t, knee], out[t, ankle], goal)
    out[t, toe] = out[t, ankle] + offset
