"""Lying down on the floor from a stand, on the back, and getting up from it.

The lie-down keeps the yaw of the stand and goes through four poses, each reached with quintic
transitions (`hsi.synth.keys.track`), the feet planted until the legs stretch:
1. a squat (0.9-1.3 s): the pelvis down to 0.5-0.6 m over the feet, the trunk leaning forward,
   the arms forward;
2. sitting on the floor behind the feet (0.7-1.0 s): the pelvis 0.33-0.42 m behind the stance,
   the hips `SEAT_CLEARANCE` above the floor, leaning back with the hands behind, knees up;
3. the legs stretch (0.7-1.0 s): the feet lift 8-10 cm as they slide out and land toes up, the
   legs straight along the floor;
4. lying back (0.9-1.3 s): the pelvis pitches back to -90 degrees (as `hsi.synth.lie` lies on a
   bed), the lowest trunk joint `lie.BACK_CLEARANCE` above the floor, the arms at the sides.

Getting up is another lie-down of the same plan (the same places and poses, timings of its own)
played backwards: a sit-up, the knees drawn in, a squat and the stand, the order of the real
take 140_09 (which rises from the floor). A played-back lie-down has every planted foot planted
still, as the backward walk (`stepping.reversed_tracks`) does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hsi.synth.keys import times, track
from hsi.synth.lie import BACK_CLEARANCE
from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble, forward_of, hip_positions
from hsi.synth.stepping import reversed_tracks

SEAT_CLEARANCE = 0.09  # m, hip joints above the floor when sitting on it
HEEL_DROP = 0.01       # m, ankle joints lower than standing when the legs lie (heels down)
TOES_UP = 1.3          # rad, foot pitch of a leg lying on its back (toes to the ceiling)


@dataclass
class FloorPlan:
    """Where the body goes (module docstring); the stand it starts from and returns to."""

    stand: PoseTracks       # one frame, the start
    squat: np.ndarray       # (3,) pelvis
    seat: np.ndarray        # (3,) pelvis
    lie: np.ndarray         # (3,) pelvis
    ankles: np.ndarray      # (2, 3) legs along the floor
    neck: float             # neck flex lying
    arms_forward: float     # shoulder flex in the squat


def _pose(stand: PoseTracks, pelvis: np.ndarray, pitch: float) -> PoseTracks:
    return stand.copy(pelvis=np.array(pelvis, np.float64)[None], pelvis_pitch=np.array([pitch]),
                      wrist_targets=None, elbow_pole=None)


def plan_floor(shape: BodyShape, last: PoseTracks, rng: np.random.Generator) -> FloorPlan:
    """A seeded floor lie from the standing frame `last`."""
    stand = last.slice(0, 1).copy(spine_flex=np.zeros((1, 3)), spine_twist=np.zeros(1),
                                  spine_side=np.zeros(1), pelvis_roll=np.zeros(1))
    yaw = float(stand.pelvis_yaw[0])
    fwd = forward_of(yaw)
    centre = np.r_[stand.ankles[0, :, :2].mean(0), 0.0]
    squat = centre - 0.08 * fwd + np.array([0, 0, rng.uniform(0.5, 0.6)])
    seat = centre - rng.uniform(0.33, 0.42) * fwd + np.array([0, 0, 1.0])
    hips = hip_positions(shape, _pose(stand, seat, -0.35))[0]
    seat[2] = 1.0 + SEAT_CLEARANCE - float(hips[:, 2].min())
    lie = seat - 0.05 * fwd
    lie[2] = 1.0
    neck = float(rng.uniform(0.1, 0.3))  # the neck joint ends the neck bone: it moves with it
    lying = _pose(stand, lie.copy(), -math.pi / 2).copy(neck_flex=np.array([neck]))
    probe = assemble(shape, lying)[0].astype(np.float64)
    lie[2] = 1.0 + BACK_CLEARANCE - float(probe[[3, 6, 9, 12], 2].min())
    hips = hip_positions(shape, _pose(stand, lie, -math.pi / 2))[0]
    ankles = hips + 0.99 * shape.leg_length * fwd  # knees about 16 degrees bent
    ankles[:, 2] = shape.ankle_height - HEEL_DROP
    return FloorPlan(stand, squat, seat, lie, ankles, neck, float(rng.uniform(0.5, 0.8)))


def _lie_down(shape: BodyShape, plan: FloorPlan, rng: np.random.Generator, fps: float
              ) -> PoseTracks:
    """The lie-down of `plan`, ending lying (module docstring, points 1-4)."""
    d = [float(rng.uniform(a, b)) for a, b in ((0.9, 1.3), (0.7, 1.0), (0.7, 1.0), (0.9, 1.3))]
    ends = np.cumsum([0.1, *d])
    keys = list(zip(ends[:-1], ends[1:], strict=True))
    t = times(ends[-1] + 0.1, fps)
    n, st = len(t), plan.stand
    pelvis = track(t, st.pelvis[0], [(*keys[0], plan.squat), (*keys[1], plan.seat),
                                     (*keys[3], plan.lie)])
    pitch = track(t, float(st.pelvis_pitch[0]), [(*keys[0], 0.4), (*keys[1], -0.35),
                                                 (*keys[3], -math.pi / 2)])
    spine = track(t, np.zeros(3), [(*keys[0], np.array([0.1, 0.1, 0.1])),
                                   (*keys[1], np.array([0.15, 0.15, 0.1])),
                                   (*keys[3], np.zeros(3))])
    neck = track(t, float(st.neck_flex[0]), [(*keys[0], -0.2), (*keys[1], 0.1),
                                            (*keys[3], plan.neck)])
    flex = track(t, np.asarray(st.shoulder_flex[0]),
                 [(*keys[0], np.full(2, plan.arms_forward)), (*keys[1], np.full(2, -0.35)),
                  (*keys[3], np.zeros(2))])
    abd = track(t, np.asarray(st.shoulder_abd[0]), [(*keys[1], np.full(2, 0.3)),
                                                    (*keys[3], np.full(2, 0.25))])
    # elbows never straight: the arm IK (`_with_ik_arms`) keeps a bent elbow's side
    elbow = track(t, np.asarray(st.elbow_flex[0]), [(*keys[0], np.full(2, 0.3)),
                                                    (*keys[1], np.full(2, 0.4)),
                                                    (*keys[3], np.full(2, 0.35))])
    # the legs: planted until they stretch, lifted 4-6 cm while they slide out, toes up
    a, b = keys[2]
    ankles = track(t, st.ankles[0], [(a, b, plan.ankles)])
    s = np.clip((t - a) / (b - a), 0.0, 1.0)
    # up and down quickly at the ends: a foot slow and low would read as a hovering stance
    lift = 1.0 - (1.0 - np.sin(np.pi * s)) ** 2
    ankles[:, :, 2] += (float(rng.uniform(0.08, 0.1)) * lift)[:, None]
    foot_pitch = track(t, np.asarray(st.foot_pitch[0]), [(a, b, np.full(2, TOES_UP))])
    # knees bend forward standing, up once sitting, straight up lying
    turn = track(t, 0.0, [(*keys[0], 0.2), (*keys[1], 1.1), (a, b, 1.45),
                          (*keys[3], math.pi / 2)])
    fwd = forward_of(np.full(n, float(st.pelvis_yaw[0])))
    pole = fwd * np.cos(turn)[:, None] + np.array([0.0, 0.0, 1.0]) * np.sin(turn)[:, None]
    base = PoseTracks.concatenate([st] * n)
    return base.copy(pelvis=pelvis, pelvis_pitch=pitch, spine_flex=spine, neck_flex=neck,
                     head_flex=np.full(n, 0.1), shoulder_flex=flex, shoulder_abd=abd,
                     elbow_flex=elbow, ankles=ankles, foot_pitch=foot_pitch,
                     knee_pole=np.repeat(pole[:, None], 2, axis=1), wrist_targets=None,
                     elbow_pole=None)


def lie_floor_tracks(shape: BodyShape, last: PoseTracks, rng: np.random.Generator,
                     fps: float = 30.0, hold_s: float = 0.5) -> tuple[PoseTracks, FloorPlan]:
    """Lie down on the floor from the standing frame `last` and stay lying `hold_s` s."""
    plan = plan_floor(shape, last, rng)
    tr = _lie_down(shape, plan, rng, fps)
    rest = int(round(hold_s * fps))
    if rest > 0:
        tr = PoseTracks.concatenate([tr, *[tr.slice(tr.num_frames - 1, tr.num_frames)] * rest])
    return tr, plan


def get_up_floor_tracks(shape: BodyShape, plan: FloorPlan, rng: np.random.Generator,
                        fps: float = 30.0) -> PoseTracks:
    """Get up from lying as `plan` lies, back to its stand (a lie-down of its own timing,
    played backwards)."""
    return reversed_tracks(_lie_down(shape, plan, rng, fps))


__all__ = ["FloorPlan", "get_up_floor_tracks", "lie_floor_tracks", "plan_floor"]
