"""Sitting down on a support and standing up from it, on the synthesis body, at 30 fps.

Geometry (support frame of `hsi.synth.supports.Support`: u to the seated person's right, v the
facing, the front edge at v = +half_v). The body starts standing with its BACK TO THE SEAT,
facing the support's facing, ankles `foot_ahead` (0.08-0.18 m) in front of the front edge; with
`start_xy` / `start_yaw` elsewhere (an approach pose facing the seat, say) it first turns and
shuffles there in 2-3 steps (`posing.step_turn`). Seated, the pelvis is `pelvis_back`
(0.13-0.20 m) behind the front edge, clamped inside the rectangle, and its height puts the hip
joints `HIP_CLEARANCE` above the seat: the pelvis joint of this body sits `hip_drop` (8.8 cm at
1.70 m) above the hips, so it ends 0.16-0.18 m above the seat (a pelvis 0.08-0.12 m above the
seat holds only for a pelvis joint at hip level; the CMU and SMPL pelvis joints sit ~10 cm above
the hips, and with the same clearance 19_14's pelvis is 0.20 m above its seat, 74_12's 0.18 m:
`hsi.synth.realism`). On a high seat (a bar stool) the feet are drawn in under the front edge and
the body perches nearer the edge so the feet still reach the floor (ValueError when they
cannot). The feet stay planted from the end of the turn to the end of the clip (ankles constant:
zero sliding).

Timing (`SitPlan`, seconds, all scaled by `pace`): sit down = lower over `descent` (hips go back
first, down from 10 % of it; the trunk leans forward to `lean_descent` at 75 %, the pelvis tips
forward), then `settle` (the trunk comes back to the seated posture, hands land). Stand up has
its own timing, not a reversed copy: a flexion-momentum phase `rise_flex` (the trunk leans to
`lean_rise`, the peak at seat-off) then the extension `rise_ext` (the pelvis rises and moves
over the feet, the trunk straightens; the last 30 % of the height comes slowly, as in 19_14).
Peak leans are 36-56 (descent) and 40-56 (rise) degrees on a 0.45 m seat, 8 degrees less per
0.1 m of extra seat height (less flexion brings the weight over the feet from a higher seat).
Posture variants: "upright" / "relaxed" / "hunched" (the seated lean); arms: "thighs" (hands on
the thighs, pushing on them to rise), "armrests" (per hand, where an armrest at
`armrest_height` lies within reach beside the rectangle) and "knees" (hunched: hands near the
knees). Durations were tuned against 19_14 (`tools/bench_synth_realism.py`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from hsi.synth.keys import ramp, track, unwrap_to
from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble, forward_of
from hsi.synth.posing import (
    fit_pelvis_height,
    hip_offsets,
    solve_spine_flex,
    stance_ankles,
    stand_pelvis_height,
    step_turn,
    support_record,
    to_motion,
    to_support,
)
from hsi.synth.supports import Support
from msq.motion import Motion

HIP_CLEARANCE = 0.085  # m, hip-joint centre above a firm seat (hsi.synth.realism docstring)
POSTURES = {"upright": (5.0, 14.0), "relaxed": (14.0, 26.0), "hunched": (34.0, 50.0)}
ARMS = ("thighs", "armrests", "knees")
_STAND_ARMS = (0.05, 0.12, 0.25)  # shoulder flex, abduction, elbow flex of a relaxed stand


@dataclass
class SitPlan:
    """Everything one sit / stand-up needs (module docstring); angles in degrees."""

    support: Support
    yaw: float  # radians, the seated facing
    ankles: np.ndarray  # (2, 3) planted ankle targets
    stand_pelvis: np.ndarray  # (3,) pelvis standing on them
    seat_pelvis: np.ndarray  # (3,) pelvis seated
    posture: str
    arms: str
    seated_lean: float
    seated_pitch: float
    knee_spread: float
    hand_frac: float  # where along the thigh the hands rest
    descent: float
    settle: float
    lean_descent: float
    pitch_descent: float
    rise_flex: float
    rise_ext: float
    lean_rise: float
    pitch_rise: float
    armrest_height: float | None = None

    def record(self) -> dict:
        out = {k: v for k, v in asdict(self).items() if k not in ("support", "ankles",
                                                                  "stand_pelvis",
                                                                  "seat_pelvis")}
        out.update(support=support_record(self.support), ankles=self.ankles.round(5).tolist(),
                   seat_pelvis=self.seat_pelvis.round(5).tolist())
        return out


def plan_sit(support, shape: BodyShape, rng: np.random.Generator, *,
             spot_xy: np.ndarray | None = None, posture: str | None = None,
             arms: str | None = None, pace: float = 1.0, armrest_height: float | None = None,
             pelvis_back: float | None = None, foot_ahead: float | None = None) -> SitPlan:
    """A seeded sit on `support` (anything `posing.to_support` takes). `spot_xy`: where along
    the front edge to sit (its projection; default the middle of a narrow seat, a random spot
    on a wide one). Raises ValueError when the feet cannot reach the floor from the seat."""
    sup = to_support(support, "sit")
    hu, hv = (float(h) for h in sup.half)
    room = max(0.0, hu - 0.22)
    if spot_xy is not None:
        u = float(np.clip(sup.to_local(np.asarray(spot_xy, float)[:2])[0], -room, room))
    else:
        u = float(rng.uniform(-1, 1) * max(0.0, hu - 0.3)) if hu > 0.4 else 0.0
    back = float(rng.uniform(0.13, 0.20)) if pelvis_back is None else pelvis_back
    ahead = float(rng.uniform(0.08, 0.18)) if foot_ahead is None else foot_ahead
    yaw = math.atan2(-sup.facing[0], sup.facing[1])
    posture = posture or str(rng.choice(list(POSTURES), p=[0.45, 0.35, 0.2]))
    if arms is None:
        choices = ["thighs"] + (["armrests"] if armrest_height is not None else []) + \
            (["knees"] if posture == "hunched" else [])
        arms = str(rng.choice(choices))
    lean = float(rng.uniform(*POSTURES[posture]))
    pitch = float(rng.uniform(0.0, 10.0) if posture == "hunched" else rng.uniform(-14.0, -4.0))
    width = shape.hip_width + float(rng.uniform(0.0, 0.12))
    # pelvis height: the hips HIP_CLEARANCE above the seat at the seated pelvis pitch
    probe = PoseTracks.standing(shape, 1, yaw=yaw)
    probe = probe.copy(pelvis_pitch=np.array([math.radians(pitch)]))
    drop = float(hip_offsets(shape, probe)[0, :, 2].mean())
    # a high seat: feet drawn in under the front edge, then perched nearer the edge
    rise = sup.height + HIP_CLEARANCE - shape.ankle_height
    room = (0.95 * shape.leg_length) ** 2 - rise ** 2
    if room <= 0.08 ** 2:
        raise ValueError(f"seat at {sup.height:.2f} m is too high for a {shape.stature:.2f} m "
                         "body to sit with its feet on the floor")
    excess = back + ahead - math.sqrt(room)
    if excess > 0:
        cut = min(excess, max(ahead + 0.02, 0.0))
        ahead, back = ahead - cut, max(back - (excess - cut), 0.08)
    v_pelvis = max(hv - back, -hv + 0.05)
    # a seat above knee height needs less trunk flexion to bring the weight over the feet
    high = 80.0 * (sup.height - 0.45)
    feet_xy = sup.to_scene(np.array([u, hv + ahead]))
    ankles = stance_ankles(shape, feet_xy, yaw, width)
    seat_xy = sup.to_scene(np.array([u, v_pelvis]))
    seat_pelvis = np.array([seat_xy[0], seat_xy[1], sup.height + HIP_CLEARANCE - drop])
    stand = PoseTracks.standing(shape, 1, xy=tuple(feet_xy), yaw=yaw).copy(
        ankles=ankles[None])
    stand_pelvis = np.array([feet_xy[0], feet_xy[1], 0.0]) + forward_of(yaw) * 0.01
    stand_pelvis[2] = stand_pelvis_height(shape, stand.copy(pelvis=stand_pelvis[None]))
    return SitPlan(
        support=sup, yaw=yaw, ankles=ankles, stand_pelvis=stand_pelvis,
        seat_pelvis=seat_pelvis, posture=posture, arms=arms, seated_lean=lean,
        seated_pitch=pitch, knee_spread=float(rng.uniform(0.05, 0.3)),
        hand_frac=float(rng.uniform(0.55, 0.8)),
        descent=pace * float(rng.uniform(0.85, 1.35)), settle=pace * float(rng.uniform(0.5, 0.9)),
        lean_descent=float(max(lean + 4.0, rng.uniform(36.0, 56.0) - high)),
        pitch_descent=float(rng.uniform(8.0, 18.0)),
        rise_flex=pace * float(rng.uniform(0.45, 0.7)),
        rise_ext=pace * float(rng.uniform(1.3, 2.1)),
        lean_rise=float(max(lean + 5.0, rng.uniform(40.0, 56.0) - high)),
        pitch_rise=float(rng.uniform(10.0, 20.0)), armrest_height=armrest_height)


# -- pose keys ------------------------------------------------------------------------------------
def _trunk(shape: BodyShape, pitch_deg: float, lean_deg: float | None
           ) -> dict[str, np.ndarray]:
    """Pelvis pitch, spine, neck and head of a trunk with this lean (head kept near level);
    `lean_deg` None: the body's own upright rest posture (all zero)."""
    if lean_deg is None:
        return {"pitch": np.array(0.0), "flex": np.zeros(3), "neck": np.array(0.0),
                "head": np.array(0.0)}
    pitch, lean = math.radians(pitch_deg), math.radians(lean_deg)
    flex = solve_spine_flex(shape, pitch, lean_deg, neck_flex=-0.2 * lean)
    return {"pitch": np.array(pitch), "flex": flex, "neck": np.array(-0.2 * lean),
            "head": np.array(-0.3 * lean)}


def _hand_targets(plan: SitPlan, shape: BodyShape, joints: np.ndarray) -> np.ndarray:
    """Seated hand (wrist) targets `(T, 2, 3)` that follow the thighs (or rest on armrests)."""
    j = joints.astype(np.float64)
    out = np.zeros((len(j), 2, 3))
    sup = plan.support
    frac = 0.92 if plan.arms == "knees" else plan.hand_frac
    for s, (hip, knee) in enumerate(((1, 4), (2, 5))):
        point = j[:, hip] + frac * (j[:, knee] - j[:, hip])
        inward = j[:, 0] - j[:, hip]
        inward[:, 2] = 0.0
        out[:, s] = point + np.array([0.0, 0.0, 0.075]) + 0.25 * inward
    if plan.arms == "armrests" and plan.armrest_height is not None:
        u_pelvis = float(sup.to_local(plan.seat_pelvis[:2])[0])
        for s, sign in ((0, -1.0), (1, 1.0)):  # left hand at -u, right at +u
            u_rest = sign * (sup.half[0] + 0.06)
            if abs(u_rest - u_pelvis) <= 0.45:
                xy = sup.to_scene(np.array([u_rest, float(sup.to_local(
                    plan.seat_pelvis[:2])[1]) + 0.18]))
                out[:, s] = [xy[0], xy[1], plan.armrest_height + 0.03]
    return out


def _with_hands(shape: BodyShape, tr: PoseTracks, plan: SitPlan, weight: np.ndarray
                ) -> PoseTracks:
    """Wrist targets blending the arms' own (angle) wrists into the seated hand targets."""
    free = assemble(shape, tr).astype(np.float64)
    seat = _hand_targets(plan, shape, free)
    w = weight[:, None, None]
    return tr.copy(wrist_targets=(1.0 - w) * free[:, [20, 21]] + w * seat)


def _knee_poles(plan: SitPlan, spread: np.ndarray) -> np.ndarray:
    """Knee bend directions `(T, 2, 3)`: forward, splayed out by `spread` `(T,)`."""
    fwd, right = forward_of(plan.yaw), forward_of(plan.yaw - math.pi / 2)
    poles = np.stack([fwd - right * spread[:, None], fwd + right * spread[:, None]], axis=1)
    return poles / np.linalg.norm(poles, axis=-1, keepdims=True)


def _base(shape: BodyShape, plan: SitPlan, t: np.ndarray) -> PoseTracks:
    tr = PoseTracks.standing(shape, len(t), yaw=plan.yaw)
    return tr.copy(ankles=np.repeat(plan.ankles[None], len(t), axis=0),
                   foot_yaw=np.full((len(t), 2), plan.yaw))


def _keyed_tracks(shape: BodyShape, plan: SitPlan, t: np.ndarray, pelvis: np.ndarray,
                  key: dict[str, np.ndarray], arms_flex: np.ndarray, elbow: np.ndarray,
                  spread: np.ndarray, fps: float) -> PoseTracks:
    """The standing base posed by the keyed trunk curves `key`, both arms alike, the knees
    spread by `spread`, and the pelvis lowered until both feet reach their targets."""
    tr = _base(shape, plan, t).copy(
        pelvis=pelvis, pelvis_pitch=key["pitch"], spine_flex=key["flex"],
        neck_flex=key["neck"], head_flex=key["head"],
        shoulder_flex=np.repeat(arms_flex[:, None], 2, 1),
        elbow_flex=np.repeat(elbow[:, None], 2, 1), knee_pole=_knee_poles(plan, spread))
    return fit_pelvis_height(shape, tr, fps)


def sit_down_tracks(plan: SitPlan, shape: BodyShape, fps: float = 30.0, hold_s: float = 0.5
                    ) -> tuple[PoseTracks, dict[str, int]]:
    """Tracks from the stand in front of the seat to seated and `hold_s` s of sitting, with the
    phase start frames ("lower", "contact", "settled")."""
    D, S = plan.descent, plan.settle
    t = np.arange(int(round((D + S + hold_s) * fps)) + 1) / fps
    stand, peak = _trunk(shape, 0.0, None), _trunk(shape, plan.pitch_descent, plan.lean_descent)
    seated = _trunk(shape, plan.seated_pitch, plan.seated_lean)
    pelvis = track(t, plan.stand_pelvis[:2], [(0.0, 0.85 * D, plan.seat_pelvis[:2])])
    z = track(t, plan.stand_pelvis[2], [(0.1 * D, D, plan.seat_pelvis[2])])
    key = {k: track(t, stand[k], [(0.05 * D, 0.75 * D, peak[k]), (0.78 * D, D + S, seated[k])])
           for k in stand}
    reach = float(plan.lean_descent) / 90.0
    arms_flex = track(t, _STAND_ARMS[0], [(0.1 * D, 0.6 * D, 0.2 + reach), (0.7 * D, D + S, 0.3)])
    elbow = track(t, _STAND_ARMS[2], [(0.1 * D, 0.6 * D, 0.6), (0.7 * D, D + S, 1.2)])
    spread = track(t, 0.0, [(0.3 * D, D + 0.5 * S, plan.knee_spread)])
    tr = _keyed_tracks(shape, plan, t, np.c_[pelvis, z], key, arms_flex, elbow, spread, fps)
    tr = _with_hands(shape, tr, plan, ramp(t, 0.55 * D, D + 0.6 * S))
    phases = {"lower": 0, "contact": int(round(D * fps)), "settled": int(round((D + S) * fps))}
    return tr, phases


def stand_up_tracks(plan: SitPlan, shape: BodyShape, fps: float = 30.0, hold_s: float = 0.5,
                    after_s: float = 0.3) -> tuple[PoseTracks, dict[str, int]]:
    """Tracks from `hold_s` s seated to standing in front of the seat (and `after_s` s of
    standing), with the phase start frames ("flex", "seat_off", "standing")."""
    H, F, E = hold_s, plan.rise_flex, plan.rise_ext
    t = np.arange(int(round((H + F + E + after_s) * fps)) + 1) / fps
    seated = _trunk(shape, plan.seated_pitch, plan.seated_lean)
    peak, stand = _trunk(shape, plan.pitch_rise, plan.lean_rise), _trunk(shape, 0.0, None)
    key = {k: track(t, seated[k], [(H, H + F, peak[k]),
                                   (H + F + 0.1 * E, H + F + 0.9 * E, stand[k])]) for k in seated}
    lunge = plan.seat_pelvis[:2] + 0.03 * forward_of(plan.yaw)[:2]
    pelvis = track(t, plan.seat_pelvis[:2], [(H + 0.2 * F, H + F, lunge),
                                             (H + 0.8 * F, H + F + 0.6 * E,
                                              plan.stand_pelvis[:2])])
    z0, z1 = plan.seat_pelvis[2], plan.stand_pelvis[2]
    # 70 % of the height comes fast, the rest slowly (the knees straighten last, as in 19_14)
    z = track(t, z0, [(H + 0.9 * F, H + F + 0.45 * E, z0 + 0.7 * (z1 - z0)),
                      (H + F + 0.2 * E, H + F + E, z1)])
    arms_flex = track(t, 0.3, [(H + 0.3 * F, H + F, 0.5), (H + F, H + F + E, _STAND_ARMS[0])])
    elbow = track(t, 1.2, [(H + 0.3 * F, H + F, 0.7), (H + F, H + F + E, _STAND_ARMS[2])])
    spread = track(t, plan.knee_spread, [(H + F, H + F + E, 0.0)])
    tr = _keyed_tracks(shape, plan, t, np.c_[pelvis, z], key, arms_flex, elbow, spread, fps)
    release = (H + 0.9 * F, H + F + 0.6 * E) if plan.arms == "armrests" else \
        (H + 0.6 * F, H + F + 0.5 * E)
    tr = _with_hands(shape, tr, plan, 1.0 - ramp(t, *release))
    phases = {"flex": int(round(H * fps)), "seat_off": int(round((H + F) * fps)),
              "standing": int(round((H + F + E) * fps))}
    return tr, phases


def seated_tracks(plan: SitPlan, shape: BodyShape, num_frames: int) -> PoseTracks:
    """`num_frames` of the settled seated pose (the last frame of `sit_down_tracks`)."""
    tr, _ = sit_down_tracks(plan, shape, 30.0, hold_s=0.0)
    last = tr.slice(tr.num_frames - 1, tr.num_frames)
    return PoseTracks.concatenate([last] * num_frames)


def turn_tracks(plan: SitPlan, shape: BodyShape, rng: np.random.Generator, fps: float,
                start_xy: np.ndarray, start_yaw: float) -> PoseTracks | None:
    """Step-turn tracks from a stand at `start_xy` facing `start_yaw` to the plan's stance, or
    None when the start is already there (within 3 cm and 15 degrees)."""
    start_xy = np.asarray(start_xy, float)[:2]
    turn = unwrap_to(plan.yaw, start_yaw) - start_yaw
    if abs(turn) > math.pi - math.radians(15) and rng.uniform(-1, 1) * turn < 0:
        turn -= math.copysign(2 * math.pi, turn)  # an about-turn may go either way
    yaw1 = start_yaw + turn
    centre = plan.ankles.mean(0)[:2]
    if np.linalg.norm(start_xy - centre) < 0.03 and abs(yaw1 - start_yaw) < math.radians(15):
        return None
    width = float(np.linalg.norm(plan.ankles[0] - plan.ankles[1]))
    ankles0 = stance_ankles(shape, start_xy, start_yaw, width)
    return step_turn(shape, rng, fps, ankles0=ankles0, yaw0=start_yaw, ankles1=plan.ankles,
                     yaw1=yaw1, pelvis_z=float(plan.stand_pelvis[2]))


def _arms_from(tr: PoseTracks, wrists: np.ndarray) -> PoseTracks:
    """A turn's tracks with wrist targets, so they concatenate with IK-armed sit tracks."""
    return tr.copy(wrist_targets=wrists,
                   knee_pole=np.repeat(forward_of(tr.pelvis_yaw)[:, None], 2, axis=1))


# -- public entry points --------------------------------------------------------------------------
def synth_sit_down(support, shape: BodyShape, rng: np.random.Generator, *,
                   start_xy: np.ndarray | None = None, start_yaw: float | None = None,
                   hold_s: float = 0.5, fps: float = 30.0, plan: SitPlan | None = None,
                   **plan_kw) -> Motion:
    """Sit down on `support` (scene-meta record, furniture surface or `Support`): optional
    step-turn from (`start_xy`, `start_yaw`), lower, settle, hold `hold_s` s. Motion `(T, 22,
    3)` at `fps`; meta: action "sit", phases (frame indices), plan, foot heights."""
    plan = plan or plan_sit(support, shape, rng, spot_xy=start_xy, **plan_kw)
    tr, phases = sit_down_tracks(plan, shape, fps, hold_s)
    parts = [tr]
    if start_xy is not None:
        turn = turn_tracks(plan, shape, rng, fps, start_xy,
                           plan.yaw if start_yaw is None else float(start_yaw))
        if turn is not None:
            free = assemble(shape, turn).astype(np.float64)[:, [20, 21]]
            parts = [_arms_from(turn, free).slice(0, turn.num_frames - 1), tr]
            phases = {"turn": 0, **{k: v + turn.num_frames - 1 for k, v in phases.items()}}
    tracks = PoseTracks.concatenate(parts) if len(parts) > 1 else tr
    return to_motion(shape, tracks, fps, "a person sits down",
                     {"generator": "hsi.synth.sit", "action": "sit", "phases": phases,
                      "plan": plan.record()})


def synth_stand_up(support, shape: BodyShape, rng: np.random.Generator, *, hold_s: float = 0.5,
                   after_s: float = 0.3, fps: float = 30.0, plan: SitPlan | None = None,
                   **plan_kw) -> Motion:
    """Stand up from sitting on `support`: `hold_s` s seated, the forward lean (momentum), the
    rise, `after_s` s standing with the back to the seat. Meta as `synth_sit_down`."""
    plan = plan or plan_sit(support, shape, rng, **plan_kw)
    tr, phases = stand_up_tracks(plan, shape, fps, hold_s, after_s)
    return to_motion(shape, tr, fps, "a person stands up",
                     {"generator": "hsi.synth.sit", "action": "stand up", "phases": phases,
                      "plan": plan.record()})


__all__ = ["ARMS", "HIP_CLEARANCE", "POSTURES", "SitPlan", "plan_sit", "seated_tracks",
           "sit_down_tracks", "stand_up_tracks", "synth_sit_down", "synth_stand_up",
           "turn_tracks"]
