"""Smooth time tracks for the sit / lie synthesis: sums of quintic steps.

A track is a start value plus a series of transitions, each moving the value by its own delta
between its own start and end times with the quintic smoothstep 6s^5 - 15s^4 + 10s^3. Every
transition starts and ends with zero velocity and zero acceleration, so any sum of them is C2:
transitions may overlap (a trunk that starts to lean while the hips are still going back) and
the track never has a velocity or acceleration jump, which is what the quality check's
acceleration bound at phase joins asks for. A single transition never overshoots its target.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from msq.rotation import wrap_angle


def smoothstep(s: np.ndarray) -> np.ndarray:
    """Quintic smoothstep of `s` (any shape), clamped to [0, 1]."""
    s = np.clip(np.asarray(s, dtype=np.float64), 0.0, 1.0)
    return s * s * s * (s * (6.0 * s - 15.0) + 10.0)


def ramp(t: np.ndarray, t0: float, t1: float) -> np.ndarray:
    """Smoothstep weight `(T,)` rising from 0 at `t0` to 1 at `t1` (a step when t1 <= t0)."""
    t = np.asarray(t, dtype=np.float64)
    if t1 <= t0:
        return (t >= t0).astype(np.float64)
    return smoothstep((t - t0) / (t1 - t0))


def track(t: np.ndarray, start: np.ndarray | float,
          moves: Sequence[tuple[float, float, np.ndarray | float]]) -> np.ndarray:
    """Values `(T, *shape)` at times `t` `(T,)`: `start`, then for each `(t0, t1, target)` in
    order a quintic transition from the previous target to `target` between t0 and t1."""
    t = np.asarray(t, dtype=np.float64)
    prev = np.asarray(start, dtype=np.float64)
    out = np.broadcast_to(prev, (len(t), *prev.shape)).copy()
    for t0, t1, target in moves:
        target = np.asarray(target, dtype=np.float64)
        w = ramp(t, t0, t1).reshape(-1, *([1] * prev.ndim))
        out = out + w * (target - prev)
        prev = target
    return out


def hold(t: np.ndarray, value: np.ndarray | float) -> np.ndarray:
    """A constant track `(T, *shape)`."""
    return track(t, value, [])


def times(duration: float, fps: float) -> np.ndarray:
    """Frame times `(T,)`: 0, 1/fps, ... up to `duration` (at least 2 frames)."""
    n = max(2, int(round(duration * fps)) + 1)
    return np.arange(n) / fps


def unwrap_to(angle: float, reference: float) -> float:
    """`angle` plus a multiple of 2 pi, as close as possible to `reference` (shortest turn)."""
    return float(reference + wrap_angle(angle - reference))
