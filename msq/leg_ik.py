"""Inverse kinematics of a leg for the foot contact cleanup (`msq.foot_cleanup`,
`msq.foot_lift`): the knee from the hip and an ankle goal, a goal beyond reach, the toe.
Every function is vectorised over frames `(N, 3)`, metres."""

from __future__ import annotations

import numpy as np


def two_bone_ik(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray,
                eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Place a leg's knee and ankle so the ankle reaches `target`, all `(N, 3)`: the hip stays,
    the thigh |knee - hip| and shin |ankle - knee| keep their lengths, the knee bends in the
    plane of the given knee. Returns (knee, ankle, reached `(N,)` bool); an unreachable target
    is approached along the hip-target line (leg straight, or folded for one too close)."""
    thigh = np.linalg.norm(knee - hip, axis=-1)
    shin = np.linalg.norm(ankle - knee, axis=-1)
    to = target - hip
    dist = np.linalg.norm(to, axis=-1)
    axis = to / np.maximum(dist, eps)[:, None]
    lo, hi = np.abs(thigh - shin) + 1e-5, thigh + shin - 1e-5
    reach = np.clip(dist, lo, hi)
    reached = (dist >= lo - 1e-9) & (dist <= hi + 1e-9)
    bend = knee - hip
    pole = bend - (bend * axis).sum(-1, keepdims=True) * axis
    norm = np.linalg.norm(pole, axis=-1)
    flat = norm < 1e-6  # a straight leg along the axis: keep the bend of the given shin instead
    if flat.any():
        alt = (ankle - hip)[flat]
        alt = alt - (alt * axis[flat]).sum(-1, keepdims=True) * axis[flat]
        pole[flat], norm[flat] = alt, np.linalg.norm(alt, axis=-1)
    pole = pole / np.maximum(norm, eps)[:, None]
    along = (thigh ** 2 - shin ** 2 + reach ** 2) / (2 * reach)
    across = np.sqrt(np.maximum(thigh ** 2 - along ** 2, 0.0))
    new_knee = hip + along[:, None] * axis + across[:, None] * pole
    return new_knee, hip + reach[:, None] * axis, reached


def within_reach(hip: np.ndarray, start: np.ndarray, goal: np.ndarray, reach: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Goals `(N, 3)` moved back along start -> goal until they lie within `reach` `(N,)` of
    the hip (`start`, the joint's own position, is within it): a pin the leg cannot reach is
    followed as far as it can, at the height asked, rather than by a leg that straightens and
    lifts the foot. Returns (goals, shortened `(N,)` bool)."""
    d0, v = start - hip, goal - start
    far = np.linalg.norm(goal - hip, axis=-1) > reach
    if far.any():
        a = (v[far] ** 2).sum(-1)
        b = 2.0 * (d0[far] * v[far]).sum(-1)
        c = (d0[far] ** 2).sum(-1) - reach[far] ** 2
        root = (-b + np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))) / np.maximum(2.0 * a, 1e-12)
        goal = goal.copy()
        goal[far] = start[far] + np.clip(root, 0.0, 1.0)[:, None] * v[far]
    return goal, far


def place_toe(ankle: np.ndarray, goal: np.ndarray, length: np.ndarray) -> np.ndarray:
    """The toe base `(N, 3)` at `length` `(N,)` from the ankle, at the goal's height (so its
    contact with the ground is what it was) and towards the goal on the ground."""
    dz = np.clip(goal[:, 2] - ankle[:, 2], -length, length)
    across = np.sqrt(np.maximum(length ** 2 - dz ** 2, 0.0))
    way = goal[:, :2] - ankle[:, :2]
    way /= np.maximum(np.linalg.norm(way, axis=-1), 1e-9)[:, None]
    return ankle + np.concatenate([across[:, None] * way, dz[:, None]], axis=1)
