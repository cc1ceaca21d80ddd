"""Free poses: a standing body that moves its arms, trunk, head and knees through random poses
within joint limits, with the feet planted exactly: the broad pose source of the motion-coverage
issue, so a tokenizer sees arm and trunk poses that no scripted move holds.

From a standing frame the body passes through `keys` random key poses, 0.5-1.1 s apart, and
comes back to the frame it started from (so the segment joins its neighbours with zero velocity
and acceleration). Every track moves by quintic transitions (`hsi.synth.keys.track`), so the
motion is C2 and its accelerations stay far below the quality bound. Per key pose:
- each wrist at a point about its shoulder, in the body frame of the standing frame, drawn by
  elevation (-75 to 80 degrees from horizontal), azimuth (-30 degrees across the chest to 100
  degrees out, from forward) and distance (0.45-0.95 of the arm's reach); the track
  interpolates those three, so a hand travels on an arc about the shoulder, never through it;
  the arm reaches it by two-bone IK (`parametric_body.assemble`), with exact bone lengths; a
  key pose that would bend an elbow the wrong way or past its limit (`quality.elbow_flexion`)
  is drawn again, and so is one the hand passes on the way to which the IK's elbow swings round
  (where the reach crosses the line of its elbow pole);
- the spine bends forward (-0.05 to 0.25 rad at each of its three joints), twists (+-0.4 rad)
  and bends sideways (+-0.2 rad); the neck and head nod (-0.3 to 0.4 and -0.2 to 0.3 rad);
- the pelvis lowers by 0-0.12 m, the knees bending over the planted feet.

    tr, record = free_pose_tracks(shape, last, rng, fps)   # last: one standing frame
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from hsi.synth.gestures import arm_reach, body_frame, standing_hold
from hsi.synth.keys import track
from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble
from hsi.synth.quality import (
    ELBOW_MAX_DEG,
    HYPEREXTENSION_TOL_DEG,
    accelerations,
    elbow_flexion,
)

ELEVATION = (-75.0, 80.0)   # degrees from horizontal (-90 = hanging)
AZIMUTH = (-30.0, 100.0)    # degrees from forward towards the arm's own side
DISTANCE = (0.45, 0.95)     # fraction of the arm's reach (an elbow bent past 150 degrees is
#                             closer than 0.26)
SPINE_FLEX = (-0.05, 0.25)  # rad, per spine joint
SPINE_TWIST = 0.4           # rad, +-
SPINE_SIDE = 0.2            # rad, +-
NECK_FLEX = (-0.3, 0.4)
HEAD_FLEX = (-0.2, 0.3)
PELVIS_DROP = (0.0, 0.12)   # m
GAP_S = (0.5, 1.1)          # between key poses
KEYS = (2, 6)               # key poses per segment (inclusive)
REDRAWS = 12                # rounds of drawing again the key poses that bend an elbow wrongly
ELBOW_ACC_MAX = 60.0        # m/s^2: above it an elbow swings round (the quality bound is 110)


def _spherical(shoulder: np.ndarray, wrist: np.ndarray, frame: dict[str, np.ndarray],
               side: int) -> np.ndarray:
    """(elevation, azimuth, distance) `(3,)` of `wrist` about `shoulder` in the body frame."""
    outward = frame["left"] if side == 0 else -frame["left"]
    d = wrist - shoulder
    r = float(np.linalg.norm(d))
    el = math.asin(float(np.clip(d @ frame["up"] / max(r, 1e-9), -1.0, 1.0)))
    az = math.atan2(float(d @ outward), float(d @ frame["fwd"]))
    return np.array([el, az, r])


def _cartesian(shoulder: np.ndarray, sph: np.ndarray, frame: dict[str, np.ndarray], side: int
               ) -> np.ndarray:
    """Wrist points `(T, 3)` of spherical tracks `(T, 3)` about `shoulder` `(T, 3)`."""
    outward = frame["left"] if side == 0 else -frame["left"]
    el, az, r = sph[:, 0:1], sph[:, 1:2], sph[:, 2:3]
    way = np.cos(el) * (np.cos(az) * frame["fwd"] + np.sin(az) * outward) + np.sin(el) * \
        frame["up"]
    return shoulder + r * way


def free_pose_tracks(shape: BodyShape, last: PoseTracks, rng: np.random.Generator,
                     fps: float = 30.0, keys: int | None = None) -> tuple[PoseTracks, dict]:
    """Tracks from the standing frame `last` (the first and last frames equal it) through
    `keys` random key poses (default 2-6, drawn), and the record {"kind": "free pose",
    "keys": n}."""
    if keys is not None and (isinstance(keys, bool) or not isinstance(keys, numbers.Integral)
                             or not 1 <= keys <= 20):
        raise ValueError(f"free_pose_tracks: keys={keys!r}; expected 1-20 key poses")
    n = int(rng.integers(KEYS[0], KEYS[1] + 1)) if keys is None else int(keys)
    frame, reach = body_frame(shape, last), arm_reach(shape)
    # key k is reached over [starts[k], starts[k] + moves[k]]; the way back to rest is last
    gaps = rng.uniform(*GAP_S, size=n + 1)
    starts = 0.1 + np.concatenate([[0.0], np.cumsum(gaps[:-1])])
    moves = gaps * rng.uniform(0.75, 1.0, size=n + 1)
    t, tr, wrists = standing_hold(last, float(starts[-1] + moves[-1] + 0.1), fps)
    spans = list(zip(starts, starts + moves, strict=True))

    def keyed(start: np.ndarray | float, draws: list) -> np.ndarray:
        """`(T, *shape of start)`: rest -> draws[0..n-1] -> rest, over `spans`."""
        targets = [*draws, np.asarray(start, np.float64)]
        return track(t, start, [(a, b, g) for (a, b), g in zip(spans, targets, strict=True)])

    spine = keyed(tr.spine_flex[0], [tr.spine_flex[0] + rng.uniform(*SPINE_FLEX, 3)
                                     for _ in range(n)])
    twist = keyed(tr.spine_twist[0], [tr.spine_twist[0] + rng.uniform(-SPINE_TWIST, SPINE_TWIST)
                                      for _ in range(n)])
    side = keyed(tr.spine_side[0], [tr.spine_side[0] + rng.uniform(-SPINE_SIDE, SPINE_SIDE)
                                    for _ in range(n)])
    neck = keyed(tr.neck_flex[0], [tr.neck_flex[0] + rng.uniform(*NECK_FLEX) for _ in range(n)])
    head = keyed(tr.head_flex[0], [tr.head_flex[0] + rng.uniform(*HEAD_FLEX) for _ in range(n)])
    pelvis = tr.pelvis.copy()
    pelvis[:, 2] -= keyed(0.0, [rng.uniform(*PELVIS_DROP) for _ in range(n)])
    out = tr.copy(spine_flex=spine, spine_twist=twist, spine_side=side, neck_flex=neck,
                  head_flex=head, pelvis=pelvis)
    # the wrists are placed about the shoulders where the moving trunk carries them, so every
    # key stays within the drawn fraction of the reach (no target out of reach)
    shoulders = assemble(shape, out)[:, [16, 17]].astype(np.float64)
    lo, hi = np.radians(ELEVATION), np.radians(AZIMUTH)
    rest = [_spherical(frame["joints"][16 + s], frame["wrists"][s], frame, s) for s in (0, 1)]

    def draw() -> np.ndarray:
        return np.array([rng.uniform(*lo), rng.uniform(*hi), reach * rng.uniform(*DISTANCE)])

    draws = [[draw() for _ in range(n)] for _ in (0, 1)]
    for _ in range(REDRAWS + 1):
        for s in (0, 1):  # starts and ends at the rest wrist exactly (up to float rounding)
            wrists[:, s] = _cartesian(shoulders[:, s], keyed(rest[s], draws[s]), frame, s)
        joints = assemble(shape, out.copy(wrist_targets=wrists)).astype(np.float64)
        elbow = elbow_flexion(joints)
        bad = (elbow < -HYPEREXTENSION_TOL_DEG) | (elbow > ELBOW_MAX_DEG)
        # where the reach passes the pole's line the IK swings the elbow round in a frame or
        # two: an elbow acceleration far above the wrists' smooth arcs says so
        for s in (0, 1):
            bad[1:-1, s] |= accelerations(joints[:, [18 + s]], fps) > ELBOW_ACC_MAX
        if not bad.any():
            break
        # the IK's elbow pole (back and out) bends some arms the wrong way: draw again the key
        # pose each bad frame is on its way to or holding (the way back to rest: the last key)
        for s in (0, 1):
            # frames before the first key's start are the stand itself and never bad
            keys_hit = np.searchsorted(starts, t[bad[:, s]], side="right") - 1
            for k in set(np.clip(keys_hit, 0, n - 1).tolist()):
                draws[s][k] = draw()
    else:  # rare (not seen in 300 seeds): an arm that still bends wrongly keeps its rest pose
        for s in (0, 1):  # about its moving shoulder, as it hangs in the standing frame
            if bad[:, s].any():
                hang = np.broadcast_to(rest[s], (len(t), 3))
                wrists[:, s] = _cartesian(shoulders[:, s], hang, frame, s)
    out = out.copy(wrist_targets=wrists)
    return out, {"kind": "free pose", "keys": n}


__all__ = ["free_pose_tracks"]
