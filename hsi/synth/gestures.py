"""Arm gestures on a standing body: waving, raising the arms, reaching up, pointing, clapping,
punching. The feet stay where they are (exactly), so a gesture never skates.

Every gesture starts from a standing frame of `PoseTracks` (with wrist targets, as
`hsi.synth.sequence` keeps them) and moves the WRIST TARGETS, in the body frame of that frame
(forward, left, up), with quintic transitions (`hsi.synth.keys.track`) plus, for waves and
claps, a sine that fades in and out with the raise. The arms reach them by two-bone IK
(`parametric_body.assemble`), so bone lengths are exact and a target out of reach is clamped.
Reach fractions are of the arm's length (upper arm + forearm).

    tr = gesture_tracks("wave", shape, last, rng, fps)   # last: one standing frame

Kinds (`GESTURES`); `hand` "left", "right" or "both" where a gesture takes one:
- "wave": the hand above the shoulder, beside the head, swung sideways 1.5-2.5 Hz; "both":
  both hands over the head.
- "raise": both arms straight up (`hand` both) or one ("reach up").
- "point": one arm straight out, forward or to its side, held.
- "clap": the hands meet in front of the chest 3-8 times at 1.6-2.6 Hz.
- "punch": fists from a guard at the chin straight forward, one hand or alternating, 3-8
  punches; the chest turns into each punch.
Timings are seeded within ranges that people use (a wave cycle 0.4-0.7 s, a jab out in
0.16-0.22 s, claps 2 Hz); the tests check the quality bounds (accelerations, joint limits).
"""

from __future__ import annotations

import math

import numpy as np

from hsi.synth.keys import ramp, times, track
from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble, forward_of

GESTURES = ("wave", "raise", "point", "clap", "punch")
HANDS = ("left", "right", "both")
_SIDE = {"left": (0,), "right": (1,), "both": (0, 1)}


def body_frame(shape: BodyShape, last: PoseTracks) -> dict[str, np.ndarray]:
    """Forward, left and up `(3,)` of the standing frame, its joints `(22, 3)` and the wrist
    targets `(2, 3)` it holds."""
    yaw = float(last.pelvis_yaw[0])
    joints = assemble(shape, last)[0].astype(np.float64)
    wrists = (joints[[20, 21]] if last.wrist_targets is None
              else np.asarray(last.wrist_targets[0], np.float64))
    return {"fwd": forward_of(yaw), "left": forward_of(yaw + math.pi / 2),
            "up": np.array([0.0, 0.0, 1.0]), "joints": joints, "wrists": wrists}


def arm_reach(shape: BodyShape) -> float:
    """Length (m) of an arm, upper arm plus forearm: the scale of every reach fraction."""
    return float(shape.lengths[18] + shape.lengths[20])


def standing_hold(last: PoseTracks, seconds: float, fps: float
                  ) -> tuple[np.ndarray, PoseTracks, np.ndarray]:
    """Frame times `(T,)` of a move of the standing body lasting `seconds` (a gesture, a free
    pose), the standing frame held over them and a copy of its wrist targets `(T, 2, 3)` to
    move."""
    t = times(seconds, fps)
    tr = PoseTracks.concatenate([last] * len(t))
    if tr.wrist_targets is None:
        raise ValueError("gesture_tracks: the standing frame needs wrist targets "
                         "(hsi.synth.sequence keeps them)")
    return t, tr, tr.wrist_targets.copy()


def _outward(frame: dict, s: int) -> np.ndarray:
    return frame["left"] if s == 0 else -frame["left"]


def _pose_track(t: np.ndarray, start: np.ndarray, goal: np.ndarray, t_up: tuple[float, float],
                t_down: tuple[float, float], shoulder: np.ndarray | None = None) -> np.ndarray:
    """`(T, 3)`: from `start` to `goal` over `t_up`, back to `start` over `t_down`. With a
    `shoulder` the hand travels on an arc around it (elevation from hanging, heading and
    distance interpolated), so a raised arm never folds up on the way as a straight line
    past the shoulder would make it."""
    w = track(t, 0.0, [(t_up[0], t_up[1], 1.0), (t_down[0], t_down[1], 0.0)])
    if shoulder is None:
        return start + w[:, None] * (goal - start)
    d0, dg = start - shoulder, goal - shoulder
    r0, rg = np.linalg.norm(d0), np.linalg.norm(dg)
    el0, elg = (math.acos(float(np.clip(-d[2] / np.linalg.norm(d), -1, 1))) for d in (d0, dg))
    h0, hg = (math.atan2(d[1], d[0]) for d in (d0, dg))
    if np.linalg.norm(d0[:2]) < 1e-3:
        h0 = hg
    el = el0 + (elg - el0) * w
    head = h0 + math.remainder(hg - h0, 2 * math.pi) * w
    way = np.stack([np.cos(head) * np.sin(el), np.sin(head) * np.sin(el), -np.cos(el)], -1)
    return shoulder + (r0 + (rg - r0) * w)[:, None] * way


def _envelope(t: np.ndarray, t_up: tuple[float, float], t_down: tuple[float, float]
              ) -> np.ndarray:
    return ramp(t, *t_up) * (1.0 - ramp(t, *t_down))


def gesture_tracks(kind: str, shape: BodyShape, last: PoseTracks, rng: np.random.Generator,
                   fps: float = 30.0, hand: str | None = None) -> tuple[PoseTracks, dict]:
    """Tracks of one gesture from the standing frame `last` (its first frame equals `last`)
    and a record {"kind", "hand", ...} of what was drawn (module docstring)."""
    if kind not in GESTURES:
        raise ValueError(f"gesture_tracks: unknown gesture {kind!r}; expected one of {GESTURES}")
    if hand is not None and hand not in HANDS:
        raise ValueError(f"gesture_tracks: hand must be one of {HANDS}, got {hand!r}")
    builder = {"wave": _wave, "raise": _raise, "point": _point, "clap": _clap,
               "punch": _punch}[kind]
    return builder(shape, last, rng, fps, hand)


def _finish(tr: PoseTracks, wrists: np.ndarray, record: dict, twist: np.ndarray | None = None
            ) -> tuple[PoseTracks, dict]:
    changes = {"wrist_targets": wrists}
    if twist is not None:
        changes["spine_twist"] = tr.spine_twist + twist
    return tr.copy(**changes), record


def _wave(shape, last, rng, fps, hand):
    hand = hand or str(rng.choice(["right", "left", "both"], p=[0.5, 0.3, 0.2]))
    f, reach = body_frame(shape, last), arm_reach(shape)
    rate, cycles = float(rng.uniform(1.5, 2.5)), int(rng.integers(3, 7))
    up, swing = float(rng.uniform(0.25, 0.4)), float(rng.uniform(0.35, 0.55))
    t_up = (0.1, 0.1 + rng.uniform(0.35, 0.55))
    t_down0 = t_up[1] + cycles / rate
    t_down = (t_down0, t_down0 + rng.uniform(0.35, 0.55))
    t, tr, wrists = standing_hold(last, t_down[1] + rng.uniform(0.2, 0.5), fps)
    env = _envelope(t, t_up, t_down)
    phase = np.sin(2 * math.pi * rate * np.maximum(t - t_up[1], 0.0)) * env
    for s in _SIDE[hand]:
        shoulder, out = f["joints"][16 + s], _outward(f, s)
        if hand == "both":  # over the head, swung from side to side together
            goal = shoulder + f["up"] * reach * 0.85 + out * reach * 0.12
            sway = f["left"] * swing * reach * 0.45
        else:  # beside the head, the forearm up, swung outwards and in
            goal = shoulder + f["up"] * reach * (0.55 + up) + out * reach * 0.35 \
                + f["fwd"] * reach * 0.15
            sway = out * swing * reach * 0.4
        wrists[:, s] = _pose_track(t, f["wrists"][s], goal, t_up, t_down, shoulder) \
            + phase[:, None] * sway
    return _finish(tr, wrists, {"kind": "wave", "hand": hand, "cycles": cycles,
                                "rate_hz": round(rate, 3)})


def _raise(shape, last, rng, fps, hand):
    hand = hand or str(rng.choice(["both", "right", "left"], p=[0.5, 0.3, 0.2]))
    f, reach = body_frame(shape, last), arm_reach(shape)
    t_up = (0.1, 0.1 + rng.uniform(0.5, 0.9))
    hold = float(rng.uniform(0.6, 2.0))
    t_down = (t_up[1] + hold, t_up[1] + hold + rng.uniform(0.5, 0.9))
    t, tr, wrists = standing_hold(last, t_down[1] + rng.uniform(0.2, 0.5), fps)
    for s in _SIDE[hand]:
        shoulder = f["joints"][16 + s]
        goal = shoulder + reach * 0.97 * _unit(f["up"] + 0.15 * _outward(f, s)
                                               + 0.1 * f["fwd"])
        wrists[:, s] = _pose_track(t, f["wrists"][s], goal, t_up, t_down, shoulder)
    return _finish(tr, wrists, {"kind": "raise", "hand": hand, "hold_s": round(hold, 3)})


def _point(shape, last, rng, fps, hand):
    hand = hand if hand in ("left", "right") else str(rng.choice(["right", "left"]))
    s = _SIDE[hand][0]
    f, reach = body_frame(shape, last), arm_reach(shape)
    way = str(rng.choice(["forward", "side"], p=[0.6, 0.4]))
    aim = f["fwd"] if way == "forward" else _outward(f, s)
    t_up = (0.1, 0.1 + rng.uniform(0.4, 0.7))
    hold = float(rng.uniform(0.8, 2.0))
    t_down = (t_up[1] + hold, t_up[1] + hold + rng.uniform(0.4, 0.7))
    t, tr, wrists = standing_hold(last, t_down[1] + rng.uniform(0.2, 0.5), fps)
    shoulder = f["joints"][16 + s]
    goal = shoulder + reach * 0.97 * _unit(aim + 0.1 * f["up"])
    wrists[:, s] = _pose_track(t, f["wrists"][s], goal, t_up, t_down, shoulder)
    return _finish(tr, wrists, {"kind": "point", "hand": hand, "direction": way,
                                "hold_s": round(hold, 3)})


def _clap(shape, last, rng, fps, hand):
    f, reach = body_frame(shape, last), arm_reach(shape)
    rate, claps = float(rng.uniform(1.6, 2.6)), int(rng.integers(3, 9))
    t_up = (0.1, 0.1 + rng.uniform(0.3, 0.5))
    t_down0 = t_up[1] + claps / rate
    t_down = (t_down0, t_down0 + rng.uniform(0.3, 0.5))
    t, tr, wrists = standing_hold(last, t_down[1] + rng.uniform(0.2, 0.4), fps)
    chest = f["joints"][9]
    centre = chest + f["fwd"] * reach * float(rng.uniform(0.5, 0.65)) \
        + f["up"] * float(rng.uniform(0.0, 0.12))
    apart = float(rng.uniform(0.28, 0.38))
    env = _envelope(t, t_up, t_down)
    # half the distance between the wrists: 0.025 m at each clap (palms touching), `apart`/2
    # between; the first clap comes one cycle after the hands arrive
    open_ = 0.025 + (apart / 2 - 0.025) * 0.5 * (1 + np.cos(2 * math.pi * rate
                                                          * np.maximum(t - t_up[1], 0.0)))
    offset = (open_ - apart / 2) * env
    for s in (0, 1):
        goal = centre + _outward(f, s) * apart / 2
        base = _pose_track(t, f["wrists"][s], goal, t_up, t_down)
        wrists[:, s] = base + _outward(f, s) * offset[:, None]
    return _finish(tr, wrists, {"kind": "clap", "hand": "both", "claps": claps,
                                "rate_hz": round(rate, 3)})


def _punch(shape, last, rng, fps, hand):
    hand = hand or str(rng.choice(["both", "right", "left"], p=[0.5, 0.3, 0.2]))
    f, reach = body_frame(shape, last), arm_reach(shape)
    n = int(rng.integers(3, 9))
    sides = [(k % 2) if hand == "both" else _SIDE[hand][0] for k in range(n)]
    if hand == "both" and rng.random() < 0.5:
        sides = [1 - s for s in sides]
    t_guard = (0.1, 0.1 + rng.uniform(0.35, 0.5))
    gap = float(rng.uniform(0.45, 0.7))
    out_s, back_s = float(rng.uniform(0.16, 0.22)), float(rng.uniform(0.2, 0.28))
    starts = [t_guard[1] + 0.1 + k * gap for k in range(n)]
    t_rest = (starts[-1] + out_s + back_s + 0.15, starts[-1] + out_s + back_s + 0.55)
    t, tr, wrists = standing_hold(last, t_rest[1] + rng.uniform(0.2, 0.4), fps)
    twist = np.zeros(len(t))
    for s in (0, 1):
        shoulder, inward = f["joints"][16 + s], -_outward(f, s)
        guard = shoulder + f["fwd"] * reach * 0.45 + inward * reach * 0.2 \
            + f["up"] * reach * 0.05
        hit = shoulder + f["fwd"] * reach * 0.95 + inward * reach * 0.12
        moves = [(t_guard[0], t_guard[1], guard)]
        for k, side in enumerate(sides):
            if side == s:
                a = starts[k]
                moves += [(a, a + out_s, hit), (a + out_s, a + out_s + back_s, guard)]
                # the chest turns into the punch: towards the other side of the punching arm
                turn = 0.22 * (1.0 if s == 1 else -1.0)
                twist += turn * (ramp(t, a - 0.05, a + out_s)
                                 - ramp(t, a + out_s, a + out_s + back_s))
        moves.append((t_rest[0], t_rest[1], f["wrists"][s]))
        wrists[:, s] = track(t, f["wrists"][s], moves)
    return _finish(tr, wrists, {"kind": "punch", "hand": hand, "punches": n}, twist)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


__all__ = ["GESTURES", "HANDS", "arm_reach", "body_frame", "gesture_tracks", "standing_hold"]
