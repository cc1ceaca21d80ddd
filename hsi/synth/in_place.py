"""Whole-body moves from a stand: crouching (a squat, picking something up from the floor) and
jumping (on the spot or forward, one or several jumps).

Both start from one standing frame of `PoseTracks` and end standing; the first frame of the
result equals that frame. The hands follow the shoulders (their offset from the shoulder in the
body frame of the start, plus the move's own arm action), so the arms go down with the body.

Crouch (`crouch_tracks`): the pelvis goes down by `drop` (0.3-0.5 m, squat) or 0.35-0.5 m
(pick up) and back by 0.05-0.15 m over 0.7-1.2 s, holds 0.3-1.0 s and rises as long; a squat
keeps the trunk fairly upright and holds the arms forward for balance, a pick-up bends the
trunk forward and takes one or both hands towards a point on the floor in front of the feet
(the wrists come within 0.15-0.4 m of the floor).
The feet stay planted exactly.

Jump (`jump_tracks`), per jump, vertical: a quintic dip of 0.12-0.2 m (the counter-movement),
a push at constant acceleration from rest to the take-off speed v0 (1.3-1.9 m/s), while the
heels rise (the toes stay on the floor), a ballistic flight under g for 2 v0 / g (0.27-0.39 s,
the pelvis 0.09-0.18 m above take-off), a landing that stops at constant deceleration over the
absorb depth, and a quintic return to the stand. Horizontal, forward jumps: the pelvis speeds
up at constant acceleration over the push, flies at constant speed and slows over the landing,
so the jump covers `distance` (0.4-0.9 m); the feet leave together and land together, the
pelvis over them once it stands. The velocities are continuous everywhere (acceleration steps
only at take-off and touch-down, as in a real jump); at a touch-down the knees can reach
100-111 m/s^2 at 30 fps, about the synthesis quality bound (110).
"""

from __future__ import annotations

import math

import numpy as np

from hsi.synth.keys import ramp, smoothstep, times, track
from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble, forward_of

G = 9.81
CROUCHES = ("squat", "pick up")


def _frame(last: PoseTracks) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    yaw = float(last.pelvis_yaw[0])
    return forward_of(yaw), forward_of(yaw + math.pi / 2), np.array([0.0, 0.0, 1.0])


def _hands_follow(shape: BodyShape, tr: PoseTracks, last: PoseTracks, extra: np.ndarray
                  ) -> PoseTracks:
    """`tr` with wrist targets = each shoulder + its offset in `last` + `extra` `(T, 2, 3)`."""
    joints0 = assemble(shape, last)[0].astype(np.float64)
    rest = np.asarray(last.wrist_targets[0], np.float64) - joints0[[16, 17]]
    shoulders = assemble(shape, tr)[:, [16, 17]].astype(np.float64)
    return tr.copy(wrist_targets=shoulders + rest[None] + extra)


def _toe_pivot(shape: BodyShape, rise: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Foot pitch `(T,)` and forward ankle shift `(T,)` that keep the toe where it was while
    the ankle rises by `rise` `(T,)` m (heels up, on the balls of the feet)."""
    rest, toe = shape.foot_rest_angle, float(shape.lengths[10])
    below = np.arcsin(np.clip(np.sin(rest) + rise / toe, -1.0, 0.999))
    return rest - below, toe * (np.cos(rest) - np.cos(below))


def crouch_tracks(shape: BodyShape, last: PoseTracks, rng: np.random.Generator,
                  fps: float = 30.0, kind: str | None = None) -> tuple[PoseTracks, dict]:
    """Crouch from the standing frame `last` and stand back up (module docstring)."""
    kind = kind or str(rng.choice(CROUCHES))
    if kind not in CROUCHES:
        raise ValueError(f"crouch_tracks: kind must be one of {CROUCHES}, got {kind!r}")
    fwd, left, up = _frame(last)
    down_s, rise_s = float(rng.uniform(0.7, 1.2)), float(rng.uniform(0.7, 1.2))
    hold = float(rng.uniform(0.3, 1.0))
    t0, t1 = 0.1, 0.1 + down_s
    t2, t3 = t1 + hold, t1 + hold + rise_s
    t = times(t3 + 0.3, fps)
    tr = PoseTracks.concatenate([last] * len(t))
    squat = kind == "squat"
    drop = float(rng.uniform(0.3, 0.5) if squat else rng.uniform(0.35, 0.5))
    back = float(rng.uniform(0.05, 0.15))
    moves = [(t0, t1, 1.0), (t2, t3, 0.0)]
    w = track(t, 0.0, moves)
    pelvis = tr.pelvis + w[:, None] * (-drop * up - back * fwd)
    pitch = float(rng.uniform(0.25, 0.4) if squat else rng.uniform(0.45, 0.65))
    bend = np.array([0.1, 0.1, 0.05]) if squat else np.array([0.3, 0.3, 0.2]) * rng.uniform(
        0.8, 1.1)
    tr = tr.copy(pelvis=pelvis, pelvis_pitch=tr.pelvis_pitch + pitch * w,
                 spine_flex=tr.spine_flex + w[:, None] * bend,
                 neck_flex=tr.neck_flex - 0.5 * pitch * w)
    extra = np.zeros((len(t), 2, 3))
    record = {"kind": kind, "drop_m": round(drop, 4), "hold_s": round(hold, 3)}
    if squat:  # arms forward at shoulder height for balance
        reach = float(shape.lengths[18] + shape.lengths[20])
        for s in (0, 1):
            extra[:, s] = w[:, None] * (fwd * reach * 0.7 + up * reach * 0.55)
        return _hands_follow(shape, tr, last, extra), record
    # pick up: the hands go to a point on the floor in front of the feet, then come back
    hands = str(rng.choice(["both", "right", "left"], p=[0.4, 0.4, 0.2]))
    record["hand"] = hands
    tr = _hands_follow(shape, tr, last, extra)
    spot = last.ankles[0].mean(0) + fwd * float(rng.uniform(0.15, 0.3))
    spot[2] = float(rng.uniform(0.08, 0.15))
    grab = ramp(t, t0 + 0.4 * down_s, t1) * (1.0 - ramp(t, t2, t2 + 0.6 * rise_s))
    wrists = tr.wrist_targets.copy()
    for s in ((0, 1) if hands == "both" else (0,) if hands == "left" else (1,)):
        goal = spot + (left if s == 0 else -left) * (0.1 if hands == "both" else 0.0)
        wrists[:, s] += grab[:, None] * (goal - wrists[:, s])
    return tr.copy(wrist_targets=wrists), record


def _jump_times(p: dict) -> dict[str, float]:
    """Phase times (s) of one jump `p` (`jump_tracks`' plan): end of the dip, take-off,
    touch-down, stop of the landing, end of the recovery."""
    a_push = p["v0"] ** 2 / (2.0 * (p["heel"] + p["dip"]))
    t_dip = p["start"] + p["dip_s"]
    t_off = t_dip + p["v0"] / a_push
    t_land = t_off + 2.0 * p["v0"] / G
    t_stop = t_land + p["v0"] / (p["v0"] ** 2 / (2.0 * (p["heel"] + p["absorb"])))
    return {"dip": t_dip, "off": t_off, "land": t_land, "stop": t_stop,
            "end": t_stop + p["recover_s"]}


def _jump_height(t: np.ndarray, p: dict, tm: dict[str, float]) -> np.ndarray:
    """Pelvis height OFFSET `(T,)` from the stand over one jump (module docstring)."""
    v0, push_h, low = p["v0"], p["heel"], -p["dip"]
    a_push = v0 * v0 / (2.0 * (push_h - low))
    a_land = v0 * v0 / (2.0 * (push_h + p["absorb"]))
    z = low * smoothstep((t - p["start"]) / p["dip_s"])
    s = t - tm["dip"]
    z = np.where(t >= tm["dip"], low + 0.5 * a_push * s * s, z)
    s = t - tm["off"]
    z = np.where(t >= tm["off"], push_h + v0 * s - 0.5 * G * s * s, z)
    s = t - tm["land"]
    z = np.where(t >= tm["land"], push_h - v0 * s + 0.5 * a_land * s * s, z)
    return np.where(t >= tm["stop"], -p["absorb"] * (1.0 - smoothstep(
        (t - tm["stop"]) / p["recover_s"])), z)


def _speed_ramp(t: np.ndarray, a: float, b: float, c: float, d: float) -> np.ndarray:
    """Travelled fraction `(T,)` of a trapezoid speed profile: up over [a, b], flat to c,
    down over [c, d] (0 before a, 1 after d)."""
    v = np.interp(t, [a, b, c, d], [0.0, 1.0, 1.0, 0.0], left=0.0, right=0.0)
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    total = 0.5 * (b - a) + (c - b) + 0.5 * (d - c)
    return np.clip(x / total, 0.0, 1.0)


def jump_tracks(shape: BodyShape, last: PoseTracks, rng: np.random.Generator,
                fps: float = 30.0, *, forward: bool | None = None, jumps: int | None = None
                ) -> tuple[PoseTracks, dict]:
    """One or more jumps from the standing frame `last` (module docstring)."""
    forward = bool(rng.random() < 0.4) if forward is None else bool(forward)
    n = int(rng.integers(1, 4) if forward else rng.integers(1, 5)) if jumps is None else jumps
    if n < 1:
        raise ValueError(f"jump_tracks: jumps must be >= 1, got {n}")
    fwd, _, up = _frame(last)
    plans, start = [], 0.15
    for _ in range(n):
        p = {"dip": float(rng.uniform(0.12, 0.2)), "dip_s": float(rng.uniform(0.3, 0.4)),
             "v0": float(rng.uniform(1.3, 1.9)), "heel": float(rng.uniform(0.04, 0.06)),
             "absorb": float(rng.uniform(0.1, 0.16)), "recover_s": float(rng.uniform(0.3, 0.45)),
             "distance": float(rng.uniform(0.4, 0.9)) if forward else 0.0, "start": start}
        p["times"] = _jump_times(p)
        plans.append(p)
        start = p["times"]["end"] + (float(rng.uniform(0.0, 0.3)) if forward else 0.0)
    t = times(start + 0.3, fps)
    tr = PoseTracks.concatenate([last] * len(t))
    pelvis, ankles = tr.pelvis.copy(), tr.ankles.copy()
    pitch, extra = tr.foot_pitch.copy(), np.zeros((len(t), 2, 3))
    lean = np.zeros(len(t))
    for p in plans:
        tm = p["times"]
        z = _jump_height(t, p, tm)
        pelvis[:, 2] += z
        travel = _speed_ramp(t, tm["dip"], tm["off"], tm["land"], tm["stop"]) * p["distance"]
        pelvis[:, :2] += travel[:, None] * fwd[:2]
        # feet: heels up over the push, fly with the pelvis (plus a tuck), heels down on landing
        rise = p["heel"] * (ramp(t, tm["dip"], tm["off"]) - ramp(t, tm["land"], tm["stop"]))
        flying = (t > tm["off"]) & (t < tm["land"])
        s = np.clip((t - tm["off"]) / (tm["land"] - tm["off"]), 0.0, 1.0)
        lift = np.where(flying, z - p["heel"], 0.0) + 0.05 * np.sin(math.pi * s) ** 2 * flying
        piv, shift = _toe_pivot(shape, rise)
        feet_go = smoothstep(s) * p["distance"]
        feet_go = np.where(t >= tm["land"], p["distance"], feet_go)
        for f in (0, 1):
            ankles[:, f, 2] += rise + lift
            ankles[:, f, :2] += (shift + feet_go)[:, None] * fwd[:2]
            pitch[:, f] += piv
        # arms back in the dip, forward and up through the take-off, down on landing
        arms = (ramp(t, p["start"], tm["dip"]) * -1.0
                + ramp(t, tm["dip"], tm["off"] + 0.1) * 2.0
                - ramp(t, tm["land"], tm["end"]) * 1.0)
        extra += (arms[:, None] * 0.22 * fwd + np.maximum(arms, 0.0)[:, None] * 0.18 * up
                  )[:, None]
        lean += 0.25 * (ramp(t, p["start"], tm["dip"]) - ramp(t, tm["dip"], tm["off"]))
    tr = tr.copy(pelvis=pelvis, ankles=ankles, foot_pitch=pitch,
                 pelvis_pitch=tr.pelvis_pitch + lean, spine_flex=tr.spine_flex
                 + lean[:, None] * np.array([0.3, 0.3, 0.1]))
    record = {"forward": forward, "jumps": n,
              "distance_m": round(sum(p["distance"] for p in plans), 4),
              "flight_s": [round(p["times"]["land"] - p["times"]["off"], 3) for p in plans]}
    return _hands_follow(shape, tr, last, extra), record


__all__ = ["CROUCHES", "crouch_tracks", "jump_tracks"]
