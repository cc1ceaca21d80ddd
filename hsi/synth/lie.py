"""Lying down on a bed or sofa and getting up from it, on the synthesis body, at 30 fps.

Geometry. The long axis of the "lie" rectangle is the body's axis; the head goes to the head end
(a bed's headboard end, i.e. against its facing, which is the bed's front = foot end; a sofa's
left or right arm, `head_end` or random). The body first sits on a long edge (a bed: the side
nearest `start_xy`, or random; a sofa: its front) with `hsi.synth.sit`, pivoting about the
pelvis: it turns a quarter turn (towards the head end), lies back (pelvis pitch to -90 degrees:
the trunk along the head direction, belly up) and swings the legs up onto the surface; the pelvis
slides in from the edge to `inset` (0.3-0.45 m, at most the middle) and along to where the head
joint ends `head_gap` (0.2-0.3 m) from the head end. Lying, the lowest trunk joint (spine1 ..
neck) is `BACK_CLEARANCE` above the surface (0.06 m: lying on its floor, the real take 140_09
has its pelvis 0.064 m and its spine 0.06-0.08 m above it), the head rests on a pillow (neck
bent forward), and the legs lie straight when the surface is long enough, else with the knees up
(a short sofa).

Getting up is a rise of its own, not the lie-down reversed: the trunk comes up (pitch -90 to
+15..25 degrees over `sit_up` s, 10-90 % in about half of it, to match 140_09's 1.03 s trunk
raise from the floor) while the legs swing off the edge first and down to the floor (their
momentum helps the trunk up), a short pause seated on the edge, then `hsi.synth.sit`'s stand-up.
The feet are planted from touchdown to the end. Differences from 140_09, which rises from the
floor: there the legs stay on the ground (a sit-up, then a squat and a stand from the floor);
from a bed the trunk raise turns the body a quarter turn as the legs drop, and the stand is from
a seat at the surface height, so it needs less forward lean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hsi.synth.keys import ramp, unwrap_to
from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble, forward_of, pelvis_frame
from hsi.synth.posing import support_record, to_motion, to_support
from hsi.synth.sit import SitPlan, plan_sit, sit_down_tracks, stand_up_tracks, turn_tracks
from hsi.synth.supports import Support
from msq.motion import Motion

BACK_CLEARANCE = 0.06  # m, lowest trunk joint above the lying surface
LEG_CLEARANCE = 0.055  # m, ankle joints above the surface when the legs lie on it


@dataclass
class LiePlan:
    """One lie-down / get-up (module docstring); angles in radians."""

    support: Support  # the "lie" rectangle
    sit: SitPlan  # sitting on the edge
    head_dir: np.ndarray  # (2,) from the pelvis towards the head end
    yaw: float  # lying yaw: forward(yaw) = -head_dir
    pelvis: np.ndarray  # (3,) lying
    neck: float
    ankles: np.ndarray  # (2, 3) lying ankle targets
    knees_up: bool
    roll: float  # sideways lean towards the head while lying back
    swing: float  # s, sit -> lying
    sit_up: float  # s, lying -> sitting on the edge
    pause: float  # s, seated on the edge before standing up

    def record(self) -> dict:
        return {"support": support_record(self.support), "sit": self.sit.record(),
                "head_dir": self.head_dir.round(6).tolist(), "yaw": self.yaw,
                "pelvis": self.pelvis.round(5).tolist(), "knees_up": self.knees_up,
                "swing": self.swing, "sit_up": self.sit_up, "pause": self.pause}


def _lying_tracks(shape: BodyShape, xy: np.ndarray, z: float, yaw: float, neck: float,
                  ankles: np.ndarray | None = None, n: int = 1) -> PoseTracks:
    tr = PoseTracks.standing(shape, n, xy=tuple(xy), yaw=yaw)
    pelvis = np.tile([xy[0], xy[1], z], (n, 1))
    out = tr.copy(pelvis=pelvis, pelvis_pitch=np.full(n, -math.pi / 2),
                  neck_flex=np.full(n, neck), head_flex=np.full(n, 0.1),
                  shoulder_abd=np.full((n, 2), 0.25), elbow_flex=np.full((n, 2), 0.3))
    return out if ankles is None else out.copy(ankles=np.repeat(ankles[None], n, axis=0))


def plan_lie(support, shape: BodyShape, rng: np.random.Generator, *,
             start_xy: np.ndarray | None = None, head_end: str | None = None,
             pace: float = 1.0, **sit_kw) -> LiePlan:
    """A seeded lie on `support` (a "lie" record of a bed or sofa, any form `to_support` takes).
    `head_end` "left"/"right" picks a sofa's end (seen from the front)."""
    sup = to_support(support, "lie")
    hu, hv = (float(h) for h in sup.half)
    u, v = sup.axes
    if hv >= hu:  # a bed: long along the facing, the head away from the front (foot end)
        head, half_long, half_short = -v, hv, hu
        side = float(rng.choice([-1.0, 1.0]))
        if start_xy is not None:
            side = 1.0 if float(sup.to_local(np.asarray(start_xy, float)[:2])[0]) >= 0 else -1.0
        normal = side * u
    else:  # a sofa: long across, sat on from the front
        choice = head_end or str(rng.choice(["left", "right"]))
        head, half_long, half_short = (-u if choice == "left" else u), hu, hv
        normal = v
    head_end_xy = sup.centre + head * half_long
    # the lying pose at a trial height: find the trunk's extent and lowest joint
    yaw = math.atan2(head[0], -head[1])  # forward(yaw) = -head
    neck = float(rng.uniform(0.15, 0.4))
    probe = assemble(shape, _lying_tracks(shape, sup.centre, 1.0, yaw, neck))[0].astype(float)
    reach_head = float((probe[15, :2] - probe[0, :2]) @ head)
    low = float(probe[[3, 6, 9, 12], 2].min()) - 1.0
    gap = float(rng.uniform(0.2, 0.3))
    along = half_long - gap - reach_head  # pelvis coordinate along `head` from the centre
    inset = min(float(rng.uniform(0.3, 0.45)), half_short)
    pelvis_xy = sup.centre + head * along + normal * (half_short - inset)
    pelvis = np.array([*pelvis_xy, sup.height + BACK_CLEARANCE - low])
    hips = probe[[1, 2]] - probe[0] + pelvis
    room = float(((hips[:, :2] - head_end_xy) @ -head).min())  # hips to the head end
    space = 2 * half_long - room - 0.12  # hips to the foot end, minus the feet
    leg = 0.97 * shape.leg_length
    knees_up = space < leg
    ankles = hips.copy()
    ankles[:, 2] = sup.height + (shape.ankle_height if knees_up else LEG_CLEARANCE)
    run = min(leg, max(space, 0.45)) if not knees_up else min(0.6, max(space, 0.35))
    drop = hips[:, 2] - ankles[:, 2]
    ankles[:, :2] += -head * np.sqrt(np.maximum(run ** 2 - drop[:, None] ** 2, 0.0))
    # sit on the long edge by the pelvis: the edge as a seat facing out
    edge = {"corners": sup.corners(), "height": sup.height, "facing": normal, "action": "sit"}
    sit = plan_sit(edge, shape, rng, spot_xy=pelvis_xy, pace=pace,
                   posture=sit_kw.pop("posture", "upright"), **sit_kw)
    # standing up right after the sit-up carries the trunk's momentum forward: less lean than
    # from a chair (140_09 peaks at 35 degrees, skeleton offset removed: hsi.synth.realism)
    sit.lean_rise = float(max(sit.seated_lean + 5.0, rng.uniform(32.0, 46.0)
                              - 80.0 * (sup.height - 0.45)))
    right = forward_of(sit.yaw - math.pi / 2)[:2]
    roll = math.copysign(math.radians(rng.uniform(8.0, 20.0)), float(head @ right))
    return LiePlan(sup, sit, head, yaw, pelvis, neck, ankles, bool(knees_up), roll,
                   swing=pace * float(rng.uniform(1.6, 2.4)),
                   sit_up=pace * float(rng.uniform(2.1, 2.8)),
                   pause=pace * float(rng.uniform(0.2, 0.6)))


def _pivot(shape: BodyShape, plan: LiePlan, t: np.ndarray, w: dict[str, np.ndarray],
           seated: PoseTracks) -> PoseTracks:
    """Tracks between seated on the edge (weights 0) and lying (weights 1): `w` holds one
    weight track per part: yaw, trunk, pelvis, feet_xy, feet_z, roll (a bump), hands."""
    n = len(t)
    yaw0 = float(seated.pelvis_yaw[0])
    yaw1 = unwrap_to(plan.yaw, yaw0)
    lying = _lying_tracks(shape, plan.pelvis[:2], float(plan.pelvis[2]), yaw1, plan.neck,
                          plan.ankles)
    tr = PoseTracks.concatenate([seated.slice(0, 1)] * n)

    def mix(a: np.ndarray, b: np.ndarray, k: str) -> np.ndarray:
        ww = w[k].reshape(-1, *([1] * (np.ndim(a) - 1)))
        return a + (b - a) * ww

    s0, l0 = tr, lying
    yaw = yaw0 + (yaw1 - yaw0) * w["yaw"]
    pelvis = np.c_[mix(s0.pelvis[:, :2], np.repeat(l0.pelvis[:, :2], n, 0), "pelvis"),
                   mix(s0.pelvis[:, 2], np.repeat(l0.pelvis[:, 2], n), "pelvis_z")]
    out = tr.copy(pelvis=pelvis, pelvis_yaw=yaw,
                  pelvis_pitch=mix(s0.pelvis_pitch, np.repeat(l0.pelvis_pitch, n), "trunk"),
                  pelvis_roll=plan.roll * w["roll"],
                  spine_flex=mix(s0.spine_flex, np.repeat(l0.spine_flex, n, 0), "trunk"),
                  neck_flex=mix(s0.neck_flex, np.repeat(l0.neck_flex, n), "trunk"),
                  head_flex=mix(s0.head_flex, np.repeat(l0.head_flex, n), "trunk"),
                  shoulder_flex=mix(s0.shoulder_flex, np.repeat(l0.shoulder_flex, n, 0),
                                    "hands"),
                  shoulder_abd=mix(s0.shoulder_abd, np.repeat(l0.shoulder_abd, n, 0), "hands"),
                  elbow_flex=mix(s0.elbow_flex, np.repeat(l0.elbow_flex, n, 0), "hands"),
                  foot_yaw=np.repeat((yaw0 + (yaw1 - yaw0) * w["feet_xy"])[:, None], 2, 1))
    # feet: their offsets in the pelvis' yaw frame blend from seated to lying, so they swing
    # round with the body; height and horizontal reach move on their own timing
    rot = pelvis_frame(out.copy(pelvis_pitch=np.zeros(n), pelvis_roll=np.zeros(n)))
    local0 = (seated.ankles[0] - seated.pelvis[0]) @ pelvis_frame(seated.slice(0, 1).copy(
        pelvis_pitch=np.zeros(1), pelvis_roll=np.zeros(1)))[0]
    local1 = (plan.ankles - plan.pelvis) @ pelvis_frame(lying.copy(
        pelvis_pitch=np.zeros(1), pelvis_roll=np.zeros(1)))[0]
    local = local0 + (local1 - local0) * w["feet_xy"][:, None, None]
    local[:, :, 2] = local0[:, 2] + (local1[:, 2] - local0[:, 2]) * w["feet_z"][:, None]
    local[:, :, 2] += 0.12 * np.sin(np.pi * w["feet_xy"])[:, None] ** 2  # clear the edge
    path = pelvis[:, None] + np.einsum("tij,tkj->tki", rot, local)
    # the feet stay exactly planted until lift-off (after touchdown), whatever the pelvis does
    planted = seated.ankles[0][None]
    g = np.stack([w["lift_xy"], w["lift_xy"], w["lift_z"]], axis=-1)[:, None]
    ankles = planted + (path - planted) * g
    ankles = _keep_knees(shape, out.copy(ankles=ankles), w["lift_z"])
    out = out.copy(ankles=ankles)
    # knees: from the seated (splayed) poles to bending in the plane square to the hip axis,
    # the plane the knee check measures in (the feet swing round beside the pelvis)
    j = assemble(shape, out).astype(np.float64)
    lateral = j[:, 2] - j[:, 1]
    square = np.cross(lateral[:, None], ankles - j[:, [1, 2]])
    square /= np.maximum(np.linalg.norm(square, axis=-1, keepdims=True), 1e-9)
    wk = w["lift_z"][:, None, None]
    poles = seated.knee_pole[0][None] * (1.0 - wk) + square * wk
    out = out.copy(knee_pole=poles / np.linalg.norm(poles, axis=-1, keepdims=True))
    free = assemble(shape, out.copy(wrist_targets=None)).astype(np.float64)[:, [20, 21]]
    hands = seated.wrist_targets[0][None]
    wh = w["hands"][:, None, None]
    return out.copy(wrist_targets=hands + (free - hands) * wh)


def _keep_knees(shape: BodyShape, tr: PoseTracks, weight: np.ndarray) -> np.ndarray:
    """Ankle targets `(T, 2, 3)` pushed out from the hips (smooth max, by `weight`) so that no
    knee folds beyond ~140 degrees while the feet swing."""
    hips = assemble(shape, tr).astype(np.float64)[:, [1, 2]]
    vec = tr.ankles - hips
    d = np.linalg.norm(vec, axis=-1, keepdims=True)
    lo, eps = 0.37 * shape.leg_length, 0.05
    soft = 0.5 * (d + lo + np.sqrt((d - lo) ** 2 + eps * eps))
    d_new = d + (soft - d) * weight[:, None, None]
    return hips + vec / np.maximum(d, 1e-9) * d_new


def lift_off(t: np.ndarray, t0: float, t1: float, speed: float = 0.3) -> np.ndarray:
    """Weight `(T,)` 0 -> 1 over [t0, t1] that leaves 0 with a finite speed (a foot leaving
    the floor lifts briskly, so it is not read as a slow planted foot), ending smoothly."""
    s = np.clip((t - t0) / max(t1 - t0, 1e-9), 0.0, 1.0)
    return speed * (1.0 - (1.0 - s) ** 2) + (1.0 - speed) * ramp(s, 0.0, 1.0)


def _seated_end(plan: LiePlan, shape: BodyShape, fps: float) -> PoseTracks:
    tr, _ = sit_down_tracks(plan.sit, shape, fps, hold_s=0.0)
    return tr.slice(tr.num_frames - 1, tr.num_frames)


def lie_down_tracks(plan: LiePlan, shape: BodyShape, fps: float = 30.0, hold_s: float = 1.0
                    ) -> tuple[PoseTracks, dict[str, int]]:
    """Sit on the edge, lie back swinging the legs up, hold; phase start frames."""
    sit, ph = sit_down_tracks(plan.sit, shape, fps, hold_s=0.15)
    W = plan.swing
    t = np.arange(int(round((W + hold_s) * fps)) + 1) / fps
    w = {"yaw": ramp(t, 0.1 * W, 0.8 * W), "trunk": ramp(t, 0.2 * W, W),
         "pelvis": ramp(t, 0.25 * W, W), "pelvis_z": ramp(t, 0.35 * W, W),
         "feet_z": ramp(t, 0.08 * W, 0.5 * W), "feet_xy": ramp(t, 0.25 * W, 0.9 * W),
         "roll": np.sin(np.pi * ramp(t, 0.15 * W, 0.95 * W)) ** 2,
         "hands": ramp(t, 0.05 * W, 0.7 * W), "lift_z": lift_off(t, 0.06 * W, 0.35 * W),
         "lift_xy": ramp(t, 0.13 * W, 0.35 * W)}
    swing = _pivot(shape, plan, t, w, sit.slice(sit.num_frames - 1, sit.num_frames))
    tracks = PoseTracks.concatenate([sit.slice(0, sit.num_frames - 1), swing])
    k = sit.num_frames - 1
    return tracks, {**ph, "swing": k, "lying": k + int(round(W * fps))}


def get_up_tracks(plan: LiePlan, shape: BodyShape, fps: float = 30.0, hold_s: float = 0.5,
                  after_s: float = 0.3) -> tuple[PoseTracks, dict[str, int]]:
    """Hold lying, sit up swinging the legs off the edge, pause, stand up; phase frames."""
    R = plan.sit_up
    t = np.arange(int(round((hold_s + R) * fps)) + 1) / fps
    H = hold_s
    # the legs lead: off the surface sideways first, then down; the trunk follows
    w = {"yaw": 1.0 - ramp(t, H + 0.05 * R, H + 0.75 * R),
         "trunk": 1.0 - ramp(t, H + 0.05 * R, H + R),
         "pelvis": 1.0 - ramp(t, H, H + 0.8 * R), "pelvis_z": 1.0 - ramp(t, H + 0.1 * R, H + R),
         "feet_xy": 1.0 - ramp(t, H, H + 0.6 * R),
         "feet_z": lift_off(-t, -(H + 0.85 * R), -(H + 0.45 * R), speed=0.5),
         "roll": np.sin(np.pi * ramp(t, H + 0.05 * R, H + 0.95 * R)) ** 2,
         "hands": 1.0 - ramp(t, H + 0.5 * R, H + R),
         "lift_z": 1.0 - ramp(t, H + 0.8 * R, H + 0.9 * R),
         "lift_xy": 1.0 - ramp(t, H + 0.6 * R, H + 0.85 * R)}
    seated = _seated_end(plan, shape, fps)
    rise = _pivot(shape, plan, t, w, seated)
    stand, ph = stand_up_tracks(plan.sit, shape, fps, hold_s=plan.pause, after_s=after_s)
    tracks = PoseTracks.concatenate([rise.slice(0, rise.num_frames - 1), stand])
    k = rise.num_frames - 1
    return tracks, {"sit_up": int(round(H * fps)), "seated": k,
                    **{name: v + k for name, v in ph.items()}}


def synth_lie_down(support, shape: BodyShape, rng: np.random.Generator, *,
                   start_xy: np.ndarray | None = None, start_yaw: float | None = None,
                   hold_s: float = 1.0, fps: float = 30.0, plan: LiePlan | None = None,
                   **plan_kw) -> Motion:
    """Lie down on `support` (a bed's or sofa's "lie" surface): from standing with the back to
    the edge (or a step-turn from `start_xy`/`start_yaw`), sit, swing the legs up, lie back,
    hold `hold_s` s. Meta: action "lie", phases, plan, foot heights."""
    plan = plan or plan_lie(support, shape, rng, start_xy=start_xy, **plan_kw)
    tracks, phases = lie_down_tracks(plan, shape, fps, hold_s)
    if start_xy is not None:
        turn = turn_tracks(plan.sit, shape, rng, fps, start_xy,
                           plan.sit.yaw if start_yaw is None else float(start_yaw))
        if turn is not None:
            free = assemble(shape, turn).astype(np.float64)[:, [20, 21]]
            turn = turn.copy(wrist_targets=free, knee_pole=np.repeat(
                forward_of(turn.pelvis_yaw)[:, None], 2, axis=1))
            tracks = PoseTracks.concatenate([turn.slice(0, turn.num_frames - 1), tracks])
            phases = {"turn": 0, **{k: v + turn.num_frames - 1 for k, v in phases.items()}}
    return to_motion(shape, tracks, fps, "a person lies down",
                     {"generator": "hsi.synth.lie", "action": "lie", "phases": phases,
                      "plan": plan.record()})


def synth_get_up(support, shape: BodyShape, rng: np.random.Generator, *, hold_s: float = 0.5,
                 after_s: float = 0.3, fps: float = 30.0, plan: LiePlan | None = None,
                 **plan_kw) -> Motion:
    """Get up from lying on `support`: hold, sit up with the legs off the edge, stand up in
    front of the edge. Meta: action "get up", phases, plan, foot heights."""
    plan = plan or plan_lie(support, shape, rng, **plan_kw)
    tracks, phases = get_up_tracks(plan, shape, fps, hold_s, after_s)
    return to_motion(shape, tracks, fps, "a person gets up",
                     {"generator": "hsi.synth.lie", "action": "get up", "phases": phases,
                      "plan": plan.record()})
