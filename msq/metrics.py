"""Pure motion metrics on joint positions: MPJPE and foot skating, the project's one definition
of each (the tokenizer report, the task table, the evaluator and hsi's scene scoring call these).

Joints are `(..., T, J, 3)` in metres in the project's z-up world frame (`msq.axes`); the
skeleton is msq.skeleton's 22 joints unless said otherwise. numpy in, floats out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d

from msq.skeleton import FEET, JOINT_INDEX

_HIPS = (JOINT_INDEX["r_hip"], JOINT_INDEX["l_hip"])


def heading_frame(joints: np.ndarray) -> np.ndarray:
    """Joints `(..., 22, 3)` z-up -> the same pose with the pelvis at the origin and the hip
    axis (right hip -> left hip, projected on the floor) along +x: the body's own frame, which
    a yaw about z and a translation take to any other."""
    j = joints - joints[..., :1, :]
    hip = j[..., _HIPS[1], :2] - j[..., _HIPS[0], :2]
    yaw = np.arctan2(hip[..., 1], hip[..., 0])
    c, s = np.cos(-yaw)[..., None], np.sin(-yaw)[..., None]
    x, y = j[..., 0], j[..., 1]
    return np.stack([c * x - s * y, s * x + c * y, j[..., 2]], axis=-1)


def facing(joints: np.ndarray) -> np.ndarray:
    """Heading `(...,)` (rad about +z, 0 facing +y, counter-clockwise: the scene convention) of
    joints `(..., 22, 3)` z-up: the floor direction perpendicular to the hip axis (right ->
    left hip), on the side the body faces."""
    hip = joints[..., _HIPS[1], :2] - joints[..., _HIPS[0], :2]
    return np.arctan2(-hip[..., 1], -hip[..., 0])


def length_mask(lengths: Sequence[int] | np.ndarray, frames: int) -> np.ndarray:
    """`(N,)` real frame counts -> `(N, frames)` bool, True on real frames."""
    return np.arange(frames)[None, :] < np.asarray(lengths).reshape(-1)[:, None]


def mpjpe(pred: np.ndarray, target: np.ndarray, mask: np.ndarray | None = None, *,
          lengths: Sequence[int] | np.ndarray | None = None, root_aligned: bool = False,
          local: bool = False) -> float:
    """Mean per-joint position error in millimetres.

    `pred`, `target`: `(..., T, J, 3)` metres, the same shape. Padded frames are left out with
    either `mask (..., T)` (True on real frames) or `lengths (N,)` real frames per motion of
    `(N, T, J, 3)` arrays; neither = every frame is real (NaN when no frame is real).
    `root_aligned` subtracts each frame's pelvis (joint 0), as HumanML3D tokenizer papers report
    it; `local` also turns each frame into the body's own heading (`heading_frame`), so it
    measures the pose alone: h3d263 integrates the heading from per-frame angular velocities,
    and a drift there turns every joint."""
    pred, target = np.asarray(pred, np.float64), np.asarray(target, np.float64)
    if pred.shape != target.shape:
        raise ValueError(f"mpjpe: shapes differ, {pred.shape} vs {target.shape}")
    if lengths is not None:
        if mask is not None:
            raise ValueError("mpjpe: pass either mask or lengths, not both")
        if pred.ndim != 4 or len(lengths) != len(pred):
            raise ValueError(f"mpjpe with lengths needs (N, T, J, 3) arrays and N lengths, got "
                             f"{pred.shape} and {len(lengths)} lengths")
        mask = length_mask(lengths, pred.shape[1])
    if local:
        pred, target = heading_frame(pred), heading_frame(target)
    elif root_aligned:
        pred = pred - pred[..., :1, :]
        target = target - target[..., :1, :]
    err = np.linalg.norm(pred - target, axis=-1).mean(-1)  # (..., T)
    if mask is None:
        return float(err.mean() * 1000.0)
    mask = np.asarray(mask, bool)
    if mask.shape != err.shape:
        raise ValueError(f"mpjpe: mask of shape {mask.shape} for motions of {err.shape} frames")
    return float(err[mask].mean() * 1000.0) if mask.any() else float("nan")


@dataclass(frozen=True)
class FootSkating:
    """Both foot-skating figures of one motion (`foot_skating`).

    speed: m/s, the mean horizontal speed of the foot joints over the (joint, frame step) pairs
        in which the joint is planted; 0 when none is. hsi's scene scoring reports this one.
    ratio: the fraction of the T - 1 frame steps in which some planted foot joint moves faster
        than the threshold, both over that step and on its `window`-step moving average (GMD's
        foot skating ratio, Karunratanakul et al. 2023). The evaluator's task table reports it.
    """

    speed: float
    ratio: float


def foot_skating(joints: np.ndarray, fps: float, support: np.ndarray | float | None = None, *,
                 feet: Sequence[int] = FEET, height: float = 0.05, threshold: float = 0.5,
                 window: int = 5, sole_offset: float = 0.0) -> FootSkating:
    """Foot skating of one motion `joints (T, J, 3)` (metres, z-up) at `fps`.

    The contact rule: foot joint f (`feet`, default the ankles and toe bases) is planted over
    the frame step (t, t + 1) when at both t and t + 1 its sole (`sole_offset` below the joint)
    lies less than `height` above its support: `support (T, len(feet))` heights of the surface
    under each foot joint (a scene's floor and seats), or one height, or None for the floor
    z = 0. A foot below its support counts as planted. Its speed over the step is the
    horizontal (x, y) displacement times `fps`. Returns both figures (`FootSkating`); with
    fewer than 2 frames there is no step and both are 0."""
    joints = np.asarray(joints, np.float64)
    if joints.ndim != 3 or joints.shape[-1] != 3:
        raise ValueError(f"foot_skating: joints must be (T, J, 3), got {joints.shape}")
    feet = list(feet)
    if not feet or max(feet) >= joints.shape[1] or min(feet) < -joints.shape[1]:
        raise ValueError(f"foot_skating: foot joints {feet} do not index joints of shape "
                         f"{joints.shape}; expected (T, 22, 3) with msq.skeleton's joints")
    if not fps > 0 or window < 1:
        raise ValueError(f"foot_skating: fps must be > 0 and window >= 1, got {fps}, {window}")
    f = joints[:, feet]                                                        # (T, F, 3)
    level = np.zeros(f.shape[:2]) if support is None else np.asarray(support, np.float64)
    try:
        level = np.broadcast_to(level, f.shape[:2])
    except ValueError:
        raise ValueError(f"foot_skating: support of shape {level.shape} for {f.shape[0]} "
                         f"frames x {f.shape[1]} foot joints; expected ({f.shape[0]}, "
                         f"{f.shape[1]}), one height or None") from None
    if len(f) < 2:
        return FootSkating(0.0, 0.0)
    low = (f[..., 2] - sole_offset - level) < height                          # (T, F)
    planted = low[1:] & low[:-1]                                              # (T-1, F)
    speed = np.linalg.norm(np.diff(f[..., :2], axis=0), axis=-1) * fps        # (T-1, F)
    # GMD's moving average (centred, zero beyond the ends) keeps one jittery step from counting
    smooth = uniform_filter1d(speed, size=window, axis=0, mode="constant")
    fast = planted & (speed > threshold) & (smooth > threshold)
    mean_speed = float(speed[planted].mean()) if planted.any() else 0.0
    return FootSkating(mean_speed, float(fast.any(axis=1).mean()))


def airborne(joints: np.ndarray, support: np.ndarray | float | None = None, *,
             feet: Sequence[int] = FEET, height: float = 0.05, sole_offset: float = 0.0
             ) -> float:
    """Share of the frames of `joints (T, J, 3)` in which no foot joint (`feet`) lies within
    `height` of its support (`support` as in `foot_skating`): the body is in the air. Real
    walking is near 0, running and jumping above; a foot cleanup that hid skating by lifting
    both feet would raise it."""
    f = np.asarray(joints, np.float64)[:, list(feet)]
    try:
        level = 0.0 if support is None else np.broadcast_to(np.asarray(support, np.float64),
                                                             f.shape[:2])
    except ValueError:
        raise ValueError(f"airborne: support of shape {np.shape(support)} for {f.shape[0]} "
                         f"frames x {f.shape[1]} foot joints; expected ({f.shape[0]}, "
                         f"{f.shape[1]}), one height or None") from None
    if len(f) == 0:
        return 0.0
    return float(((f[..., 2] - sole_offset - level) >= height).all(axis=1).mean())
