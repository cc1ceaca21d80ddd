"""Running: a straight run from a stand to a stand, from a jog to a fast run (2.3-3.8 m/s).

Construction (`RunStyle.sample` draws every number; each stage reads only the earlier ones):
1. footfalls alternate along the facing of the start, `width` apart across it; the first three
   steps grow (0.35, 0.6, 0.85 of the steady step), the last three shrink (0.8, 0.55, 0.3) and a
   closing step brings the trailing foot beside the leading one, at the stance width of the
   start;
2. timing: a steady step lasts 1 / cadence (2.5-2.9 steps/s, Froude-scaled by leg length: the
   CMU jog 02_03 runs 2.6 m/s); a growing or shrinking step lasts longer. A foot stays down for
   `duty` of the next step (0.38-0.5 steady: 0.15-0.2 s on the ground), so between its toe-off
   and the other foot's landing both feet are in the air; near the start and the stop the duty
   passes 1 and the stances overlap (no flight), as when a run begins or ends. Every foot joint
   is 5 cm above the floor in 25-33 % of the steady frames (8 seeds), 45.5 % in 02_03, whose
   feet leave the floor faster;
3. each foot is planted exactly from its landing (slightly toe-up, flat after a quarter of the
   stance) until the heel rises, then rolls over its fixed toe to the toe-off; the swing carries
   the ankle to its next footfall with a minimum-jerk profile, up to a heel kick of 0.2-0.4 m;
4. the pelvis is over the stance foot at mid-stance (a monotone progress through those knots,
   smoothed) and rises and falls once per step, lowest at mid-stance and highest in the flight,
   with the half-range g (T / 2 pi)^2 of a step of period T: the top of that curve falls at g,
   as a body in the air does. It is lowered wherever a leg could not reach its foot with the
   knee bent at least `knee_flex` (30-40 degrees, the running knee) at mid-stance and 15
   degrees at landing and toe-off;
5. the elbows bend to 65-90 degrees (the hands stay in front, below the shoulders: higher, the
   arm IK would fold the elbow up), the shoulders swing against the legs and the trunk leans
   forward, all in proportion to the speed, so the run starts and ends in the standing pose.
Accelerations stay under the synthesis quality bound (`hsi.synth.quality.MAX_ACCELERATION`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.ndimage import gaussian_filter1d

from hsi.synth.keys import smoothstep
from hsi.synth.parametric_body import BodyShape, PoseTracks, forward_of, max_pelvis_height
from hsi.synth.walk import lower_envelope, spline_through, toe_dir

G = 9.81
GROW = (0.35, 0.6, 0.85)      # the first steps, of the steady step
SHRINK = (0.8, 0.55, 0.3)     # the last steps before the closing one
START_S = 0.2                 # standing before the first foot lifts
END_S = 0.6                   # from the closing footfall to the end


@dataclass(frozen=True)
class RunStyle:
    """Seeded variation of a run. Angles in radians, lengths in metres, times in seconds."""

    speed: float = 3.0           # steady speed
    cadence: float = 2.7         # steady steps per second
    duty: float = 0.45           # stance time of a steady step, of the step period
    width: float = 0.08          # lateral distance between left and right footfalls
    kick: float = 0.3            # highest ankle rise over its standing height in a swing
    knee_flex: float = 0.6       # smallest stance knee flexion
    toe_out: float = 0.05        # feet turned outwards from the heading
    toe_off: float = 0.7         # toe-down roll of the foot at toe-off
    strike: float = 0.15         # toe-up angle at landing
    lean: float = 0.14           # forward trunk lean at speed
    arm_swing: float = 0.45      # shoulder flexion amplitude at speed
    elbow: float = 1.35          # elbow flexion at speed
    rotation: float = 0.08       # pelvis yaw oscillation at speed
    sway: float = 0.012          # lateral pelvis sway towards the stance foot

    @classmethod
    def sample(cls, rng: np.random.Generator, shape: BodyShape,
               speed: float | None = None) -> RunStyle:
        leg = shape.leg_length / 0.85
        u = rng.uniform
        v = float(u(2.3, 3.8)) if speed is None else float(speed)
        return cls(
            speed=v, cadence=float((2.5 + 0.1 * (v - 2.3)) * u(0.96, 1.04) / math.sqrt(leg)),
            duty=float(0.47 - 0.04 * (v - 2.3) + u(-0.03, 0.03)),
            width=float(shape.hip_width * u(0.25, 0.6)), kick=float(leg * u(0.2, 0.4)),
            knee_flex=float(np.radians(u(30.0, 40.0))), toe_out=float(u(0.0, 0.1)),
            toe_off=float(u(0.6, 0.8)), strike=float(u(0.08, 0.2)),
            lean=float(np.radians(u(5.0, 12.0))), arm_swing=float(u(0.3, 0.55)),
            elbow=float(np.radians(u(65.0, 90.0))), rotation=float(u(0.05, 0.1)),
            sway=float(leg * u(0.008, 0.016)))


@dataclass(frozen=True)
class Footfall:
    foot: int            # 0 left, 1 right
    land: float          # s; -inf for the standing start
    off: float           # s; toe-off, inf for the final stance
    xy: np.ndarray       # (2,) ankle ground position
    yaw: float           # foot yaw
    ratio: float         # step length of the steady step (0 standing)


def plan_footfalls(shape: BodyShape, last: PoseTracks, style: RunStyle, distance: float,
                   first: int) -> list[Footfall]:
    """Every footfall of the run in time order, the two standing ones first (point 1, 2)."""
    yaw = float(last.pelvis_yaw[0])
    fwd, left = forward_of(yaw)[:2], forward_of(yaw + math.pi / 2)[:2]
    a0 = np.asarray(last.ankles[0], np.float64)
    centre = a0[:, :2].mean(0)
    stand_w = float(abs((a0[0, :2] - a0[1, :2]) @ left))
    period = 1.0 / style.cadence
    step = style.speed * period
    steady = max(2, int(round(distance / step - sum(GROW) - sum(SHRINK))))
    ratios = [*GROW, *([1.0] * steady), *SHRINK]
    s = np.cumsum(ratios) * step
    periods = [period / (0.7 + 0.3 * r) for r in ratios] + [1.6 * period]
    falls = [Footfall(f, -math.inf, math.inf, a0[f, :2].copy(), float(last.foot_yaw[0, f]), 0.0)
             for f in (0, 1)]
    lands = START_S + np.cumsum(periods)
    n = len(ratios)
    for k in range(n + 1):
        foot = (first + k) % 2
        side = 1.0 if foot == 0 else -1.0
        if k >= n - 1:  # the last footfall and the closing one stand as the start did
            half, along = stand_w / 2, s[-1]
        else:
            half, along = (style.width + (stand_w - style.width) * (1 - ratios[k])) / 2, s[k]
        xy = centre + along * fwd + side * half * left
        falls.append(Footfall(foot, float(lands[k]), math.inf, xy,
                              yaw + side * style.toe_out, ratios[k] if k < n else 0.0))
    # toe-offs: the first stepper lifts at START_S, then each foot leaves `duty` into the next
    # step (over 1 near the ends: both feet down for a moment)
    out = []
    for i, f in enumerate(falls):
        if i == first:
            off = START_S
        elif i < 2:  # the standing foot pushes off as the first step lands
            off = falls[2].land + 0.05
        elif i - 2 < n - 1:
            k = i - 2
            off = f.land + _duty(style, f.ratio) * periods[k + 1]
        else:
            off = math.inf
        out.append(Footfall(f.foot, f.land, off, f.xy, f.yaw, f.ratio))
    return out


def _duty(style: RunStyle, ratio: float) -> float:
    return style.duty + (1.25 - style.duty) * (1.0 - ratio)


def _foot_track(falls: list[Footfall], t: np.ndarray, shape: BodyShape, style: RunStyle,
                pitch0: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ankle `(T, 3)`, pitch `(T,)` and yaw `(T,)` of one foot through its footfalls (point 3)."""
    ankle, pitch, yaw = np.zeros((len(t), 3)), np.zeros(len(t)), np.zeros(len(t))
    foot_len, rest = float(shape.lengths[10]), shape.foot_rest_angle
    for i, f in enumerate(falls):
        nxt = falls[i + 1] if i + 1 < len(falls) else None
        base = np.array([f.xy[0], f.xy[1], shape.ankle_height])
        toe = base + foot_len * toe_dir(np.array(f.yaw), np.array(rest))
        roll = style.toe_off * (0.5 + 0.5 * nxt.ratio) if nxt else 0.0
        land = f.land if math.isfinite(f.land) else t[0] - 1.0
        strike = style.strike * f.ratio
        m = (t >= land) & (t < f.off)
        tc = min(f.off, land + 1.0) - land
        p = (pitch0 if not math.isfinite(f.land) else
             strike * (1 - smoothstep((t[m] - land) / (0.25 * tc))))
        p = np.broadcast_to(p, (int(m.sum()),)).astype(np.float64)
        if nxt:  # the heel rises and the foot rolls over its fixed toe
            heel = max(land + 0.5 * tc, f.off - 0.14)
            p = p - (roll + p) * smoothstep((t[m] - heel) / (f.off - heel))
        ank = np.where((p < 0)[:, None], toe - foot_len * toe_dir(np.full(len(p), f.yaw),
                                                                 rest - p), base)
        ankle[m], pitch[m], yaw[m] = ank, p, f.yaw
        if nxt is None:
            continue
        m = (t >= f.off) & (t < nxt.land)
        tau = (t[m] - f.off) / (nxt.land - f.off)
        start = toe - foot_len * toe_dir(np.array(f.yaw), np.array(rest + roll))
        goal = np.array([nxt.xy[0], nxt.xy[1], shape.ankle_height])
        z0 = start[2] - shape.ankle_height
        peak = max(style.kick * (0.35 + 0.65 * nxt.ratio), z0 + 0.02)
        land_at = 1.0 if nxt.ratio > 0 else 0.85
        fall = PchipInterpolator([0.4, 0.6, 0.8, 0.93, 1.0],
                                 [peak, 0.8 * peak, 0.5 * peak, 0.18 * peak, 0.0])
        tau = np.minimum(tau / land_at, 1.0)  # the closing foot is down a little early
        b = smoothstep(tau)
        z = np.where(tau < 0.4, z0 + (peak - z0) * smoothstep(tau / 0.4),
                     fall(np.clip(tau, 0.4, 1.0)))
        p_sw = np.where(tau < 0.7, -roll * (1 - smoothstep(tau / 0.35)),
                        style.strike * nxt.ratio * smoothstep((tau - 0.7) / 0.3))
        toe_drop = foot_len * (np.sin(rest - p_sw) - np.sin(rest))
        ankle[m, :2] = start[:2] + (goal[:2] - start[:2]) * b[:, None]
        ankle[m, 2] = shape.ankle_height + np.maximum(z, toe_drop + 0.005 * np.sin(np.pi * tau))
        pitch[m], yaw[m] = p_sw, f.yaw + (nxt.yaw - f.yaw) * b
    return ankle, pitch, yaw


def run_tracks(shape: BodyShape, last: PoseTracks, rng: np.random.Generator, fps: float = 30.0,
               distance: float | None = None, style: RunStyle | None = None
               ) -> tuple[PoseTracks, dict]:
    """Run straight ahead about `distance` m (default 5-12) from the standing frame `last` and
    stop standing (module docstring); the first frame's feet are `last`'s. Returns the tracks
    and a record (speed, cadence, steps, distance, and `steady`: the frames `[a, b)` at 95 % of
    the speed or more, None if it never gets there)."""
    style = style or RunStyle.sample(rng, shape)
    distance = float(rng.uniform(6.0, 14.0)) if distance is None else float(distance)
    if distance < 2.0:
        raise ValueError(f"run_tracks: distance {distance:.2f} m is too short to run (>= 2 m)")
    first = int(rng.integers(2))
    falls = plan_footfalls(shape, last, style, distance, first)
    yaw0 = float(last.pelvis_yaw[0])
    fwd, left = forward_of(yaw0)[:2], forward_of(yaw0 + math.pi / 2)[:2]
    t_end = falls[-1].land + END_S
    t = np.arange(int(math.ceil(t_end * fps)) + 1) / fps
    feet = [_foot_track([f for f in falls if f.foot == k], t, shape, style,
                        float(last.foot_pitch[0, k])) for k in (0, 1)]
    # pelvis: over each stance foot at mid-stance, up and down once per step (point 4)
    steps = falls[2:]
    centre0 = falls[0].xy * 0.5 + falls[1].xy * 0.5
    along = [float((f.xy - centre0) @ fwd) for f in steps]
    mids = [f.land + 0.5 * min(f.off - f.land, nxt.land - f.land)
            for f, nxt in zip(steps[:-1], steps[1:], strict=True)]
    p_t = [0.0, START_S, *mids, steps[-1].land + 0.3, t_end + 1.0]
    p_s = [0.0, 0.0, *along[:-1], along[-1], along[-1]]
    progress = gaussian_filter1d(spline_through(p_t, p_s, t), 0.04 * fps, mode="nearest")
    speed = np.gradient(progress) * fps
    r = np.clip(gaussian_filter1d(speed, 0.1 * fps, mode="nearest") / style.speed, 0.0, 1.0)
    z_stand = float(last.pelvis[0, 2])
    z_t, z_v, leg_t, leg_v = [0.0, START_S], [z_stand, z_stand], [0.0, START_S], [0.0, 0.0]
    for f, nxt, mid in zip(steps[:-1], steps[1:], mids, strict=True):
        half = G * (1.0 / (style.cadence * 2 * math.pi)) ** 2 * f.ratio
        z_t.append(mid)
        z_v.append(z_stand - 0.02 * f.ratio - half)
        if f.off < nxt.land:
            z_t.append(0.5 * (f.off + nxt.land))
            z_v.append(z_stand - 0.02 * f.ratio + half)
        leg_t.append(f.land)
        leg_v.append((1.0 if f.foot == 0 else -1.0) * f.ratio)
    z_t += [steps[-1].land + 0.3, t_end + 1.0]
    z_v += [z_stand, z_stand]
    leg_t += [steps[-1].land, t_end + 1.0]
    leg_v += [0.0, 0.0]
    leg = spline_through(leg_t, leg_v, t)
    side = gaussian_filter1d(np.roll(leg, int(round(0.1 * fps))), 0.05 * fps, mode="nearest")
    n = len(t)
    pelvis = np.zeros((n, 3))
    pelvis[:, :2] = (centre0 + progress[:, None] * fwd + (style.sway * side * r)[:, None] * left)
    pelvis[:, 2] = spline_through(z_t, z_v, t, smooth=True)
    lean = style.lean * r
    heading = np.full(n, yaw0)
    tr = PoseTracks(
        pelvis=pelvis, pelvis_yaw=heading - style.rotation * leg,
        pelvis_pitch=0.04 + 0.6 * lean, pelvis_roll=0.04 * side * r,
        spine_flex=np.stack([0.2 * lean, 0.2 * lean, 0.1 * lean], axis=-1),
        spine_twist=1.6 * style.rotation * leg, spine_side=np.zeros(n),
        neck_flex=-0.5 * lean, head_flex=np.full(n, 0.05),
        ankles=np.stack([f[0] for f in feet], axis=1),
        foot_pitch=np.stack([f[1] for f in feet], axis=1),
        foot_yaw=np.stack([f[2] for f in feet], axis=1),
        shoulder_flex=np.stack([-1, 1], axis=-1) * (style.arm_swing * leg)[:, None]
        + (0.05 + 0.1 * r)[:, None],
        shoulder_abd=np.repeat((0.12 + 0.06 * r)[:, None], 2, axis=1),
        elbow_flex=np.repeat((0.3 + (style.elbow - 0.3) * r)[:, None], 2, axis=1))
    tr.knee_pole = np.stack([forward_of(tr.pelvis_yaw) + forward_of(tr.foot_yaw[:, k])
                             for k in (0, 1)], axis=1)
    # the knee is most bent at mid-stance and near straight (15 degrees) at landing and toe-off
    width = 0.3 * style.duty / style.cadence
    mid = np.exp(-0.5 * ((t[:, None] - np.asarray(mids)[None]) / width) ** 2).max(axis=1)
    bent = np.radians(15.0) + (style.knee_flex - np.radians(15.0)) * mid
    knee_min = np.radians(8.0) + (bent - np.radians(8.0)) * r
    bound = max_pelvis_height(shape, tr, knee_min)
    tr.pelvis[:, 2] = lower_envelope(np.minimum(tr.pelvis[:, 2], bound), 0.03 * fps)
    steady = np.flatnonzero(r >= 0.95)
    record = {"speed": round(style.speed, 3), "cadence": round(style.cadence, 3),
              "steps": len(steps), "distance": round(along[-1], 3),
              "steady": [int(steady[0]), int(steady[-1]) + 1] if len(steady) else None}
    return tr, record


__all__ = ["Footfall", "RunStyle", "plan_footfalls", "run_tracks"]
