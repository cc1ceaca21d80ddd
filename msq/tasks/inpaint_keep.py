"""Putting what inpainting was given back into its output, in joint space (`msq.tasks.inpaint`).

The masked transformer regenerates every token whose span leaves the kept region, and at the
coarse scales every span does, so the decoded kept part drifts (the residual scales add onto
regenerated coarse tokens) and a root integrated through regenerated frames moves what follows.
The task therefore returns the kept part as given and fits the generated part to it:

- temporal modes (`keep_frames`): the kept frames are the source's own. Each generated stretch
  is re-anchored: turned about z and moved so that, at each seam, its pelvis and hip-axis
  heading are the source's (interpolated linearly over a stretch that has a seam at both
  ends). The pose left at a seam (the generated version of the kept frame against the source)
  is then blended away inside the generated stretch over `blend` frames (offset blending: the
  generated motion keeps its shape, the correction fades linearly).
- spatial modes (`keep_joints`): the kept joints are the source's own; the regenerated joints
  are carried, frame by frame, by the rigid yaw + translation that takes the generated pelvis
  and hip axis to the source's.

`seam_step` measures what a viewer would see at a seam: the largest mean joint step across one,
against the motion's own median step.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from msq.foot_cleanup import runs
from msq.metrics import facing
from msq.rotation import rotate_z, wrap_angle


def _anchor(gen: np.ndarray, src: np.ndarray, a: int, b: int) -> np.ndarray:
    """Frames `[a, b)` of `gen` `(T, 22, 3)` turned and moved so that at the kept frames beside
    them (a - 1, b) the generated pelvis and heading are the source's; `(T, 22, 3)` with every
    frame carried by the transform of the nearest end (for the seam blend)."""
    frames = len(gen)
    seams = [t for t in (a - 1, b) if 0 <= t < frames]
    turn = {t: float(wrap_angle(facing(src[t:t + 1]) - facing(gen[t:t + 1]))[0]) for t in seams}
    t = np.arange(frames)
    if len(seams) == 2:
        u = np.clip((t - seams[0]) / (seams[1] - seams[0]), 0.0, 1.0)
    else:
        u = np.zeros(frames)
    first, last = turn[seams[0]], turn[seams[-1]]
    angle = first + u * wrap_angle(last - first)
    pelvis = gen[:, :1]
    turned = rotate_z(gen - pelvis, angle) + pelvis
    move = {s: src[s, 0] - turned[s, 0] for s in seams}
    shift = (1 - u)[:, None] * move[seams[0]] + u[:, None] * move[seams[-1]]
    shift[:, 2] = 0.0  # heights are the motion's own: the floor does not move
    return turned + shift[:, None]


def keep_frames(gen: np.ndarray, src: np.ndarray, kept: np.ndarray, blend: int) -> np.ndarray:
    """Joints `(T, 22, 3)` with the `kept (T,)` frames of `src` and the other frames of `gen`,
    re-anchored and blended at the seams (module docstring)."""
    kept = np.asarray(kept, bool)
    out = np.array(src, np.float64, copy=True)
    if kept.all():
        return out
    if not kept.any():
        return np.array(gen, np.float64, copy=True)
    frames = len(out)
    for a, b in runs(~kept):
        fitted = _anchor(gen, src, a, b)
        piece = fitted[a:b].copy()
        t = np.arange(a, b)
        for seam in (a - 1, b):
            if 0 <= seam < frames:
                w = np.clip(1.0 - np.abs(t - seam) / (blend + 1), 0.0, 1.0)
                piece += w[:, None, None] * (src[seam] - fitted[seam])
        out[a:b] = piece
    return out


def keep_joints(gen: np.ndarray, src: np.ndarray, kept: Sequence[int]) -> np.ndarray:
    """Joints `(T, 22, 3)`: the `kept` joints of `src`, the others of `gen` carried per frame
    by the yaw + translation that takes gen's pelvis and hip axis to src's."""
    turn = wrap_angle(facing(src) - facing(gen))
    carried = rotate_z(gen - gen[:, :1], turn) + src[:, :1]
    out = carried
    out[:, list(kept)] = src[:, list(kept)]
    return out


def seam_step(joints: np.ndarray, kept: np.ndarray) -> tuple[float, float]:
    """(largest mean joint step across a seam between kept and generated frames, the median
    mean joint step of the motion), mm per frame."""
    step = np.linalg.norm(np.diff(joints, axis=0), axis=-1).mean(axis=1) * 1000.0   # (T-1,)
    kept = np.asarray(kept, bool)
    at = np.flatnonzero(kept[1:] != kept[:-1])
    return (float(step[at].max()) if len(at) else 0.0), float(np.median(step))
