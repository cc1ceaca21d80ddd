"""Measured facts about a motion: facing, body states per frame, action segments, steps.

Used by the alignment (which part of a real take is the seated or lying segment, where the body
faces at the anchor frame) and by the captions (`hsi.synth.language.describe_motion`: how many
steps, which way, how fast). Everything here works on joints `(T, 22, 3)` in metres, z-up, in
any horizontal placement; nothing assumes the take starts at the origin or facing +y.

Body states per frame (thresholds in `StateConfig`, calibrated on the CMU takes in
../shared/data/cmu; h is the pelvis height above the lowest foot joint, L the leg length
hip -> knee -> ankle):
- "lie": the trunk (pelvis -> neck) tilts more than `lie_trunk_deg` from vertical and h < 0.45 L
  (140_09 frames 0-150: 76-88 deg, h = 0.04-0.06 L).
- "ground": sitting or crouching on the floor: h < 0.45 L, trunk more upright.
- "sit": both thighs within `sit_thigh_deg` of horizontal, h < 0.92 L and the pelvis slower
  than `still_speed` (74_12: thighs 0-3 deg, h = 0.6 L; 19_14's seat: 22-29 deg, h = 0.75 L;
  walking has a near-vertical stance thigh, 131_01 55-90 deg).
- "stand": everything else.
Segments are runs of one state after a median filter of `smooth_s` seconds; runs shorter than
`min_segment_s` merge into their neighbour. A stand run splits into "walk" and "stand" where
the pelvis moves faster than `walk_speed` for at least `min_walk_s`. A sit or lie segment
carries its `hold`, the frames where the body has come to rest: for sit, the pelvis within
`hold_band` m of its lowest height in the segment; for lie, the trunk within `hold_tilt_deg` of
its flattest. A "sit" or "lie" clip ends with the hold and a "stand up" clip begins with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy import ndimage

from msq.skeleton import FEET, JOINT_INDEX

STATES = ("stand", "sit", "lie", "ground")
_STATE_CODE = {s: k for k, s in enumerate(STATES)}


@dataclass(frozen=True)
class StateConfig:
    """Thresholds of the per-frame states (module docstring)."""

    lie_trunk_deg: float = 60.0
    sit_thigh_deg: float = 45.0
    sit_height: float = 0.92   # h / L below which a still body with flat thighs sits
    ground_height: float = 0.45  # h / L below which the pelvis is on the floor
    still_speed: float = 0.35  # m/s; a seated pelvis moves slower than this
    walk_speed: float = 0.25   # m/s; a standing pelvis faster than this walks ...
    min_walk_s: float = 0.5    # ... for at least this long (shorter runs join their neighbour)
    smooth_s: float = 0.2
    min_segment_s: float = 0.15
    hold_band: float = 0.02    # m above the lowest pelvis height of a sit segment
    hold_tilt_deg: float = 10.0  # degrees below the flattest trunk of a lie segment


@dataclass(frozen=True)
class Segment:
    """Frames `[start, stop)` of one `action` ("walk", "stand", "sit", "lie", "ground"); `hold`
    `(start, stop)` of a sit/lie segment's resting frames; `target` an optional object label
    ("chair") the captions name."""

    action: str
    start: int
    stop: int
    hold: tuple[int, int] | None = None
    target: str | None = None

    def __len__(self) -> int:
        return self.stop - self.start

    def with_target(self, target: str | None) -> Segment:
        return replace(self, target=target)


# -- geometry of one pose ---------------------------------------------------------------------
def _unit2(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-9)


def facing(joints: np.ndarray) -> np.ndarray:
    """Horizontal facing `(T, 2)` unit of joints `(T, 22, 3)`: (left - right) x up of the hips
    and shoulders together, the way the chest and pelvis point (checked on the CMU takes: the
    walking direction of 131_01, the knees of the seated 74_12)."""
    j = np.asarray(joints, dtype=np.float64)
    across = (j[:, JOINT_INDEX["l_hip"]] - j[:, JOINT_INDEX["r_hip"]]
              + j[:, JOINT_INDEX["l_shoulder"]] - j[:, JOINT_INDEX["r_shoulder"]])
    # z-up, right-handed: facing f has the left side at up x f, so f = across x up
    return _unit2(np.stack([across[:, 1], -across[:, 0]], axis=-1))


def body_axis(joints: np.ndarray) -> np.ndarray:
    """Horizontal direction `(T, 2)` unit from the pelvis to the neck: where the head lies of a
    lying body (its facing is not horizontal)."""
    j = np.asarray(joints, dtype=np.float64)
    return _unit2(j[:, JOINT_INDEX["neck"], :2] - j[:, JOINT_INDEX["pelvis"], :2])


def leg_length(joints: np.ndarray) -> float:
    """Median hip -> knee -> ankle length (m) over frames and both legs."""
    j = np.asarray(joints, dtype=np.float64)
    out = []
    for hip, knee, ankle in (("l_hip", "l_knee", "l_ankle"), ("r_hip", "r_knee", "r_ankle")):
        a, b, c = (j[:, JOINT_INDEX[n]] for n in (hip, knee, ankle))
        out.append(np.linalg.norm(b - a, axis=-1) + np.linalg.norm(c - b, axis=-1))
    return float(np.median(np.concatenate(out)))


def trunk_tilt(joints: np.ndarray) -> np.ndarray:
    """Angle `(T,)` in degrees of pelvis -> neck from vertical."""
    j = np.asarray(joints, dtype=np.float64)
    v = j[:, JOINT_INDEX["neck"]] - j[:, JOINT_INDEX["pelvis"]]
    return np.degrees(np.arccos(np.clip(v[:, 2] / np.maximum(np.linalg.norm(v, axis=1), 1e-9),
                                        -1.0, 1.0)))


def thigh_drop(joints: np.ndarray) -> np.ndarray:
    """Angle `(T,)` in degrees of the steeper thigh below horizontal (90 standing, 0 seated)."""
    j = np.asarray(joints, dtype=np.float64)
    out = []
    for hip, knee in (("l_hip", "l_knee"), ("r_hip", "r_knee")):
        v = j[:, JOINT_INDEX[knee]] - j[:, JOINT_INDEX[hip]]
        out.append(np.degrees(np.arcsin(np.clip(-v[:, 2] / np.maximum(
            np.linalg.norm(v, axis=1), 1e-9), -1.0, 1.0))))
    return np.max(out, axis=0)


def pelvis_speed(joints: np.ndarray, fps: float, smooth_s: float = 0.2) -> np.ndarray:
    """Horizontal pelvis speed `(T,)` in m/s, central differences smoothed over `smooth_s`."""
    p = np.asarray(joints, dtype=np.float64)[:, 0, :2]
    if len(p) < 2:
        return np.zeros(len(p))
    v = np.linalg.norm(np.gradient(p, axis=0), axis=1) * fps
    return ndimage.uniform_filter1d(v, max(1, round(smooth_s * fps)), mode="nearest")


# -- states and segments ----------------------------------------------------------------------
def frame_states(joints: np.ndarray, fps: float, config: StateConfig | None = None) -> np.ndarray:
    """State name per frame `(T,)` (module docstring), before smoothing."""
    cfg = config or StateConfig()
    j = np.asarray(joints, dtype=np.float64)
    L = leg_length(j)
    h = (j[:, 0, 2] - j[:, list(FEET), 2].min(axis=1)) / max(L, 1e-6)
    tilt, thigh, speed = trunk_tilt(j), thigh_drop(j), pelvis_speed(j, fps, cfg.smooth_s)
    state = np.full(len(j), "stand", dtype=object)
    low = h < cfg.ground_height
    sit = (thigh < cfg.sit_thigh_deg) & (h < cfg.sit_height) & (speed < cfg.still_speed)
    state[sit & ~low] = "sit"
    state[low] = "ground"
    state[low & (tilt > cfg.lie_trunk_deg)] = "lie"
    return state.astype(str)


def _runs(codes: np.ndarray) -> list[tuple[int, int, int]]:
    """(code, start, stop) of each run of equal values."""
    edges = np.flatnonzero(np.diff(codes)) + 1
    starts = np.r_[0, edges]
    stops = np.r_[edges, len(codes)]
    return [(int(codes[a]), int(a), int(b)) for a, b in zip(starts, stops, strict=True)]


def segment_motion(motion: Any, config: StateConfig | None = None) -> list[Segment]:
    """Action segments of a `Motion` (or anything with `joints` and `fps`), in time order,
    covering every frame (module docstring)."""
    cfg = config or StateConfig()
    j, fps = np.asarray(motion.joints, dtype=np.float64), float(motion.fps)
    codes = np.array([_STATE_CODE[s] for s in frame_states(j, fps, cfg)])
    width = max(1, round(cfg.smooth_s * fps)) | 1  # odd window
    if len(codes) >= width:
        codes = ndimage.median_filter(codes, size=width, mode="nearest")
    runs = _runs(codes)
    shortest = max(1, round(cfg.min_segment_s * fps))
    while len(runs) > 1 and min(b - a for _, a, b in runs) < shortest:
        k = min(range(len(runs)), key=lambda i: runs[i][2] - runs[i][1])
        nb = k - 1 if k == len(runs) - 1 or (k > 0 and runs[k - 1][2] - runs[k - 1][1]
                                             >= runs[k + 1][2] - runs[k + 1][1]) else k + 1
        code = runs[nb][0]
        lo, hi = min(runs[k][1], runs[nb][1]), max(runs[k][2], runs[nb][2])
        runs[min(k, nb):max(k, nb) + 1] = [(code, lo, hi)]
        merged: list[tuple[int, int, int]] = []  # neighbours of one state join
        for r in runs:
            if merged and merged[-1][0] == r[0]:
                merged[-1] = (r[0], merged[-1][1], r[2])
            else:
                merged.append(r)
        runs = merged
    speed = pelvis_speed(j, fps, cfg.smooth_s)
    out = []
    for code, a, b in runs:
        state = STATES[code]
        if state == "stand":
            out += _split_walks(speed[a:b] > cfg.walk_speed, a, round(cfg.min_walk_s * fps))
            continue
        hold = None
        if state == "sit":
            z = j[a:b, 0, 2]
            rest = np.flatnonzero(z <= z.min() + cfg.hold_band)
            hold = (a + int(rest[0]), a + int(rest[-1]) + 1)
        elif state == "lie":  # flat out: within `hold_tilt_deg` of the flattest frame
            tilt = trunk_tilt(j[a:b])
            rest = np.flatnonzero(tilt >= tilt.max() - cfg.hold_tilt_deg)
            hold = (a + int(rest[0]), a + int(rest[-1]) + 1)
        out.append(Segment(state, a, b, hold))
    return out


def _split_walks(moving: np.ndarray, offset: int, shortest: int) -> list[Segment]:
    """A stand run as walk / stand segments: runs of `moving` frames, where runs shorter than
    `shortest` frames take the state of the run before them (the first of the next)."""
    runs = [list(r) for r in _runs(moving.astype(int))]
    keep: list[list[int]] = []
    for r in runs:
        if keep and (r[2] - r[1] < shortest or keep[-1][0] == r[0]):
            keep[-1][2] = r[2]
        elif not keep or keep[-1][2] - keep[-1][1] >= shortest:
            keep.append(r)
        else:  # the first run was too short: it takes the next run's state
            keep[-1] = [r[0], keep[-1][1], r[2]]
    return [Segment("walk" if c else "stand", offset + a, offset + b) for c, a, b in keep]


def action_clip(segments: list[Segment], action: str, num_frames: int,
                lead: int | None = None) -> tuple[int, int]:
    """Frames `[start, stop)` of a take that show `action`, for the HUMANISE anchor rule:
    "sit": from the first frame to the end of the first seated hold (anchor: the last frame);
    "stand up": from the start of the last seated hold to the end (anchor: the first frame);
    "lie": from the first frame to the end of the first lying hold; "walk": from the start of
    the first walk to the end of the take or of the standing that follows it. With `lead`
    (frames), a sit or lie clip starts at most that many frames before its segment instead of
    at the first frame. `ValueError` when the take has no such segment."""
    kinds = {"sit": ("sit",), "stand up": ("sit",), "lie": ("lie",), "walk": ("walk",)}
    if action not in kinds:
        raise ValueError(f"action must be one of {sorted(kinds)}, got {action!r}")
    found = [s for s in segments if s.action in kinds[action]]
    if not found:
        have = ", ".join(f"{s.action} {s.start}-{s.stop}" for s in segments)
        raise ValueError(f"no {kinds[action][0]} segment for {action!r} (segments: {have})")
    if action == "stand up":
        seg = found[-1]
        return (seg.hold or (seg.start, seg.stop))[0], num_frames
    seg = found[0]
    if action == "walk":
        k = segments.index(seg)
        stop = seg.stop
        if k + 1 < len(segments) and segments[k + 1].action == "stand":
            stop = segments[k + 1].stop
        return seg.start, stop
    start = 0 if lead is None else max(0, seg.start - lead)
    return start, (seg.hold or (seg.start, seg.stop))[1]


# -- steps ------------------------------------------------------------------------------------
def count_steps(joints: np.ndarray, fps: float, *, swing_speed: float = 0.6,
                min_stride: float = 0.15) -> int:
    """Steps taken in joints `(T, 22, 3)`: swings of either foot (the mean of ankle and toe
    moving faster than `swing_speed` m/s horizontally) that carry it at least `min_stride` m."""
    j = np.asarray(joints, dtype=np.float64)
    if len(j) < 3:
        return 0
    steps = 0
    for ankle, toe in (("l_ankle", "l_foot"), ("r_ankle", "r_foot")):
        foot = (j[:, JOINT_INDEX[ankle], :2] + j[:, JOINT_INDEX[toe], :2]) / 2
        v = np.linalg.norm(np.gradient(foot, axis=0), axis=1) * fps
        v = ndimage.uniform_filter1d(v, max(1, round(0.05 * fps)), mode="nearest")
        for code, a, b in _runs((v > swing_speed).astype(int)):
            if code and np.linalg.norm(foot[min(b, len(foot) - 1)] - foot[max(a - 1, 0)]) \
                    >= min_stride:
                steps += 1
    return steps


def count_hops(j: np.ndarray, fps: float, lift: float = 0.08, min_s: float = 0.08) -> int:
    """Flight phases of joints `(T, 22, 3)`: runs of at least `min_s` s in which both feet (the
    lower of ankle and toe, each) are more than `lift` m above their usual stance height (the
    25th percentile: rigs differ in how high the foot joints sit)."""
    feet = np.minimum(j[:, [7, 8], 2], j[:, [10, 11], 2])
    up = (feet > np.percentile(feet, 25, axis=0) + lift).all(axis=1).astype(int)
    edges = np.flatnonzero(np.diff(np.r_[0, up, 0]))
    return int(sum(b - a >= min_s * fps for a, b in zip(edges[::2], edges[1::2], strict=True)))


def heading_turn(j: np.ndarray) -> float:
    """Total facing change (degrees, + = left / counter-clockwise) over joints `(T, 22, 3)`,
    frame to frame, so turning left then right adds up to the net turn."""
    f = facing(j)
    return math.degrees(float(np.sum(np.arctan2(f[:-1, 0] * f[1:, 1] - f[:-1, 1] * f[1:, 0],
                                                (f[:-1] * f[1:]).sum(1)))))
