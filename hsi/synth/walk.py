"""Procedural walking along a planned path, and standing idle, on the synthesis body.

Order of construction (each stage only reads the earlier ones):
1. the path (e.g. `scenes.navigation.plan_path`) is resampled and smoothed (Gaussian, 0.15 m) so
   the heading turns gradually; curvature k lengthens a "turn-weighted" arc length by
   sqrt(1 + (0.8 k)^2), so steps in tight turns are shorter and, at a constant cadence, slower
   (gentle curves barely change them; a sharp corner becomes a few pivoting steps);
2. footsteps first: from standing (feet together), two shorter starting steps, steady steps,
   two shorter stopping steps and a closing step that brings the trailing foot beside the
   leading one. Footholds alternate left/right, offset by half the stance width from the path;
   each gets a land time from the cadence. On a short path the cruising speed is capped
   (`effective_speed`);
3. cadence from speed and leg length: step rate (1.2 + 0.7 v) Hz up to 1 m/s, then
   1.9 + 0.35 (v - 1) Hz, times sqrt(0.85 m / leg length) (Froude scaling): 110 steps/min at
   0.9 m/s, 114 at 1 m/s, 120 at 1.3 m/s for 0.85 m legs; the published 100-120 steps/min at
   1.2-1.4 m/s and the CMU subject of 131_01 (1.04 m/s at 108 steps/min, 0.80 m legs) agree;
   step length = v / rate;
4. each foot: during stance the ankle (heel-strike and flat phases) or the toe (heel-off roll)
   is exactly fixed, so there is no sliding by construction; the swing moves the ankle
   horizontally with a minimum-jerk profile and vertically along a broad bell (peak at 40 % of
   the swing, scaled by the style's clearance and the step length), keeps the foot
   plantarflexed after the toe-off (`foot_pitch` < 0) through early swing and dorsiflexes it
   for the heel strike (> 0); a slow short (turning) step lifts higher, never hovers;
5. the pelvis passes midway between the footholds at each heel strike (a C2 spline of progress
   along the path), sways towards the stance foot, rolls (stance hip up) and rotates with the
   legs; its HEIGHT is the highest at which both legs reach their ankle targets with the knees
   flexed at least the style's minimum (`body.max_pelvis_height`), smoothed from below; that
   gives the 4-6 cm vertical oscillation of the inverted-pendulum gait and never an unreachable
   target;
6. arms swing counter to the legs, the trunk counter-rotates and leans forward with speed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator
from scipy.ndimage import gaussian_filter1d, maximum_filter1d

from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble, forward_of, max_pelvis_height
from msq.motion import Motion

FPS = 30.0
_START_FACTORS = (0.55, 0.85)   # first steps from standing, fraction of the steady step
_STOP_FACTORS = (0.8, 0.55)     # last steps before the closing step


@dataclass
class WalkStyle:
    """Seeded variation of a walk. Angles in radians, lengths in metres, times in seconds."""

    speed: float = 0.95          # cruising speed on straight path
    cadence_scale: float = 1.0   # multiplies the speed-derived step rate
    stance_width: float = 0.14   # lateral distance between the left and right footholds
    toe_out: float = 0.08        # feet turned outwards from the heading
    knee_flex: float = 0.36      # smallest knee flexion while walking (about 21 deg)
    clearance: float = 0.05      # sets the swing height (mid-swing toe about 1.6 x this)
    heel_strike: float = 0.30    # toe-up angle at heel strike
    toe_off: float = 0.60        # toe-down roll angle at toe-off
    sway: float = 0.025          # lateral pelvis sway amplitude
    pelvis_roll: float = 0.06    # pelvic obliquity amplitude
    pelvis_rotation: float = 0.07  # pelvis yaw oscillation amplitude
    arm_swing: float = 0.30      # shoulder flexion amplitude at the cruising speed
    elbow_bend: float = 0.35     # elbow flexion at rest
    trunk_lean: float = 0.06     # forward trunk lean at the cruising speed
    start_pause: float = 0.4     # standing before the first step
    end_pause: float = 0.5       # standing after the closing step

    @classmethod
    def sample(cls, rng: np.random.Generator, shape: BodyShape,
               speed: float | None = None) -> WalkStyle:
        """A seeded style; widths and clearance scale with the body (hip width, leg length)."""
        leg = shape.leg_length / 0.85
        u = rng.uniform
        return cls(
            speed=float(u(0.9, 1.1)) if speed is None else float(speed),
            cadence_scale=float(np.clip(rng.normal(1.0, 0.03), 0.93, 1.07)),
            stance_width=float(shape.hip_width * u(0.95, 1.25)), toe_out=float(u(0.03, 0.14)),
            knee_flex=float(np.radians(u(21.0, 26.0))), clearance=float(leg * u(0.045, 0.065)),
            heel_strike=float(u(0.25, 0.35)), toe_off=float(u(0.6, 0.8)),
            sway=float(leg * u(0.018, 0.032)), pelvis_roll=float(u(0.04, 0.08)),
            pelvis_rotation=float(u(0.05, 0.09)), arm_swing=float(u(0.2, 0.4)),
            elbow_bend=float(u(0.25, 0.5)), trunk_lean=float(u(0.03, 0.1)),
            start_pause=float(u(0.35, 0.6)), end_pause=float(u(0.4, 0.7)),
        )


def step_rate(speed: float, shape: BodyShape, style: WalkStyle) -> float:
    """Steps per second at `speed` m/s (module docstring, point 3)."""
    base = 1.2 + 0.7 * speed if speed <= 1.0 else 1.9 + 0.35 * (speed - 1.0)
    return base * np.sqrt(0.85 / shape.leg_length) * style.cadence_scale


def effective_speed(style: WalkStyle, path_length: float) -> float:
    """The cruising speed on a path of `path_length` m: nobody hurries over a short distance,
    so the style's speed is capped at 0.45 + 0.35 * length m/s (0.8 m/s for 1 m, 1.5 for 3 m)."""
    return float(min(style.speed, 0.45 + 0.35 * path_length))


# -- path ---------------------------------------------------------------------------------------
@dataclass
class _Path:
    s: np.ndarray      # (M,) arc length
    xy: np.ndarray     # (M, 2)
    yaw: np.ndarray    # (M,) unwrapped heading
    u: np.ndarray      # (M,) turn-weighted arc length

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions `(K, 2)` and headings `(K,)` at arc lengths `s` `(K,)`."""
        s = np.clip(s, 0.0, self.s[-1])
        xy = np.stack([np.interp(s, self.s, self.xy[:, d]) for d in range(2)], axis=-1)
        return xy, np.interp(s, self.s, self.yaw)


def smooth_path(path_xy: np.ndarray, sigma: float = 0.15, spacing: float = 0.02,
                turn_cost: float = 0.8) -> _Path:
    """The path resampled every `spacing` m and smoothed with a Gaussian of `sigma` m; the end
    points stay exact (odd reflection padding keeps straight continuations straight)."""
    p = np.asarray(path_xy, dtype=np.float64)[:, :2]
    keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9]
    p = p[keep]
    if len(p) < 2:
        raise ValueError("path: needs at least two distinct points")
    arc = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))]
    n = max(2, int(np.ceil(arc[-1] / spacing)) + 1)
    s = np.linspace(0.0, arc[-1], n)
    q = np.stack([np.interp(s, arc, p[:, d]) for d in range(2)], axis=-1)
    k = min(int(3 * sigma / (s[1] - s[0])) + 1, n - 1)
    if k > 0:
        padded = np.concatenate([2 * q[0] - q[k:0:-1], q, 2 * q[-1] - q[-2:-k - 2:-1]])
        q = gaussian_filter1d(padded, sigma / (s[1] - s[0]), axis=0, mode="nearest")[k:-k]
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    s = np.r_[0.0, np.cumsum(seg)]
    d = np.gradient(q, axis=0)
    yaw = np.unwrap(np.arctan2(-d[:, 0], d[:, 1]))
    curvature = np.abs(np.gradient(yaw)) / np.maximum(np.gradient(s), 1e-9)
    # gentle curves barely shorten the steps, tight turns a lot (a pivot turn in the limit)
    weight = np.sqrt(1.0 + (turn_cost * curvature) ** 2)
    u = np.r_[0.0, np.cumsum(weight[1:] * np.diff(s))]
    return _Path(s=s, xy=q, yaw=yaw, u=u)


# -- footsteps ----------------------------------------------------------------------------------
@dataclass
class Footstep:
    """One foothold: foot (0 left, 1 right), land time (s), ankle xy, yaw, step length (along
    the turn-weighted path), arc length `s` of the path point it sits beside."""

    foot: int
    time: float
    xy: np.ndarray
    yaw: float
    length: float
    s: float = 0.0


def plan_footsteps(path: _Path, shape: BodyShape, style: WalkStyle
                   ) -> tuple[list[Footstep], list[Footstep], float]:
    """(initial footholds [left, right], the steps in order, steady step length)."""
    rate = step_rate(style.speed, shape, style)
    step0 = style.speed / rate
    total = path.u[-1]
    fixed = sum(_START_FACTORS) + sum(_STOP_FACTORS)
    steady = max(0, int(round(total / step0 - fixed)))
    factors = np.array([*_START_FACTORS, *([1.0] * steady), *_STOP_FACTORS])
    if total < fixed * step0:  # a short path: fewer, shorter steps
        factors = np.array([0.55, 0.45]) if total > 0.4 * step0 else np.array([1.0])
    lengths_u = factors * total / factors.sum()
    u_holds = np.r_[np.cumsum(lengths_u), total]  # the closing step lands beside the last
    s_holds = np.interp(u_holds, path.u, path.s)
    xy, yaw = path.at(np.r_[0.0, s_holds])
    normal = -np.stack([np.cos(yaw), np.sin(yaw)], axis=-1)  # left of the heading

    s_all = np.r_[0.0, s_holds]

    def hold(i: int, foot: int, time: float, length: float) -> Footstep:
        side = 1.0 if foot == 0 else -1.0
        return Footstep(foot, time, xy[i] + side * normal[i] * style.stance_width / 2,
                        float(yaw[i] + side * style.toe_out), float(length), float(s_all[i]))

    first = 0 if np.interp(s_holds[0] * 0.5, path.s, path.yaw) >= yaw[0] else 1  # inner foot
    initial = [hold(0, 0, -np.inf, 0.0), hold(0, 1, -np.inf, 0.0)]
    steps, t = [], style.start_pause
    dt0 = 1.0 / rate
    for i, su in enumerate(lengths_u.tolist() + [0.0]):
        ratio = min(1.0, su / step0) if i < len(lengths_u) else 0.5
        t += dt0 * (0.75 + 0.25 * ratio)
        steps.append(hold(i + 1, (first + i) % 2, t, su))
    return initial, steps, step0


# -- signals ------------------------------------------------------------------------------------
def spline_through(times: list[float], values: list[float], t: np.ndarray,
                   smooth: bool = False) -> np.ndarray:
    """Interpolation through (times, values), held constant outside. `smooth`: a C2 cubic
    spline with zero end slopes; otherwise shape-preserving PCHIP (C1, no overshoot, so a gait
    signal comes to rest exactly at its last knot)."""
    x, y = np.asarray(times), np.asarray(values)
    order = np.argsort(x)
    x, y = x[order], y[order]
    keep = np.r_[True, np.diff(x) > 1e-6]
    x, y = x[keep], y[keep]
    if len(x) < 2:
        return np.full(len(t), y[0] if len(y) else 0.0)
    fit = CubicSpline(x, y, bc_type="clamped") if smooth else PchipInterpolator(x, y)
    return fit(np.clip(t, x[0], x[-1]))


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10 - 15 * x + 6 * x * x)  # minimum-jerk (quintic) blend


def lower_envelope(x: np.ndarray, sigma: float) -> np.ndarray:
    """A smooth curve `(T,)` at or below `x` `(T,)` that follows its shape: a Gaussian blur of
    `sigma` frames, pushed down where it exceeds `x` by a blurred, widened copy of the excess
    (a few rounds), and finally clipped to `x` (by then a clip of well under a millimetre)."""
    y = gaussian_filter1d(x, sigma, mode="nearest")
    width = 2 * int(np.ceil(2 * sigma)) + 1
    for _ in range(12):
        excess = np.maximum(y - x, 0.0)
        if excess.max() < 1e-5:
            break
        y = y - 1.5 * gaussian_filter1d(maximum_filter1d(excess, width, mode="nearest"),
                                        sigma, mode="nearest")
    return np.minimum(y, x)


# -- feet ---------------------------------------------------------------------------------------
def toe_dir(yaw: np.ndarray, below: np.ndarray) -> np.ndarray:
    """Unit ankle -> toe directions `(..., 3)` of a foot facing `yaw` pitched `below` the
    horizontal (radians, + = toe down)."""
    return np.stack([-np.sin(yaw) * np.cos(below), np.cos(yaw) * np.cos(below),
                     -np.sin(below)], axis=-1)


def _foot_tracks(holds: list[Footstep], contra: list[float], t: np.ndarray, shape: BodyShape,
                 style: WalkStyle, step0: float) -> tuple[np.ndarray, ...]:
    """Ankle `(T, 3)`, pitch `(T,)` and yaw `(T,)` of one foot through its footholds `holds`
    (the first is the standing start); `contra[i]` is the contralateral heel strike that ends
    hold i's single support (hold i's heel rises before it and its toe leaves after it)."""
    n_t = len(t)
    ankle, pitch, yaw = np.zeros((n_t, 3)), np.zeros(n_t), np.zeros(n_t)
    foot_len, rest = shape.lengths[10], shape.foot_rest_angle
    for i, h in enumerate(holds):
        nxt = holds[i + 1] if i + 1 < len(holds) else None
        dt = 1.0 / step_rate(style.speed, shape, style)
        travel = 0.0 if nxt is None else float(np.linalg.norm(nxt.xy - h.xy))
        roll = style.toe_off * min(1.0, travel / (1.6 * step0)) if nxt else 0.0
        strike = style.heel_strike * min(1.0, h.length / step0) if np.isfinite(h.time) else 0.0
        land = h.time if np.isfinite(h.time) else -1e9
        toe_off = contra[i] + 0.2 * dt if nxt else np.inf
        heel_off = max(min(land + 0.35 * dt, toe_off - 0.1), contra[i] - 0.35 * dt) if nxt \
            else np.inf
        flat_at = land + 0.25 * dt
        end = nxt.time if nxt else np.inf
        base = np.array([h.xy[0], h.xy[1], shape.ankle_height])
        m = (t >= land) & (t < toe_off)
        p = strike * (1 - _smoothstep((t[m] - land) / (flat_at - land)))
        if nxt:  # heel-off: the foot rolls over the fixed toe
            p -= roll * _smoothstep((t[m] - heel_off) / max(toe_off - heel_off, 1e-3))
        toe = base + foot_len * toe_dir(np.array(h.yaw), np.array(rest))
        ank = np.where((p < 0)[:, None],
                       toe - foot_len * toe_dir(np.full(m.sum(), h.yaw), rest - p), base)
        ankle[m], pitch[m], yaw[m] = ank, p, h.yaw
        if nxt is None:
            continue
        # swing from the toe-off pose to the next heel strike
        m = (t >= toe_off) & (t < end)
        tau = (t[m] - toe_off) / (end - toe_off)
        start = toe - foot_len * toe_dir(np.array(h.yaw), np.array(rest + roll))
        goal = np.array([nxt.xy[0], nxt.xy[1], shape.ankle_height])
        b = _smoothstep(tau)
        strike_n = style.heel_strike * min(1.0, nxt.length / step0)
        # the foot stays plantarflexed through early swing (the toe trails low while the ankle
        # is high, as in the CMU takes), levels by 3/4 of the swing, then dorsiflexes to strike
        p_sw = np.where(tau < 0.75, -roll * (1 - _smoothstep((tau - 0.3) / 0.45)),
                        strike_n * _smoothstep((tau - 0.75) / 0.25))
        # short (turning) steps lift the foot higher, not lower: a slow foot must not hover
        lift = style.clearance * (1.0 + 0.5 * max(0.0, 1.0 - travel / step0))
        z0 = start[2] - shape.ankle_height
        # a broad bell: rise with zero start velocity (continuing the heel-off roll) to a peak,
        # higher for long steps, at 40 % of the swing; a shape-preserving descent that meets
        # the floor still descending (no hovering just above it, no overshoot below)
        peak = max(lift * (1.0 + 1.1 * min(1.0, travel / step0)) + 0.3 * z0, z0)
        fall = PchipInterpolator([0.4, 0.6, 0.82, 0.93, 1.0],
                                 [peak, 0.8 * peak, 0.45 * peak, 0.15 * peak, 0.0])
        z_above = np.where(tau < 0.4, z0 + (peak - z0) * _smoothstep(tau / 0.4),
                           fall(np.clip(tau, 0.4, 1.0)))
        # keep the toe above its flat level whatever the pitch does
        toe_drop = foot_len * (np.sin(rest - p_sw) - np.sin(rest))
        z_above = np.maximum(z_above, toe_drop + 0.004 * np.sin(np.pi * tau))
        ankle[m, :2] = start[:2] + (goal[:2] - start[:2]) * b[:, None]
        ankle[m, 2] = shape.ankle_height + z_above
        pitch[m] = p_sw
        yaw[m] = h.yaw + (np.angle(np.exp(1j * (nxt.yaw - h.yaw)))) * b
    return ankle, pitch, yaw


# -- the walk -----------------------------------------------------------------------------------
def walk_tracks(path_xy: np.ndarray, shape: BodyShape, style: WalkStyle, fps: float = FPS
                ) -> tuple[PoseTracks, list[Footstep]]:
    """Pose tracks of a walk along `path_xy` `(N, 2)` and its footsteps (module docstring)."""
    path = smooth_path(path_xy)
    style = replace(style, speed=effective_speed(style, float(path.s[-1])))
    initial, steps, step0 = plan_footsteps(path, shape, style)
    t_end = steps[-1].time + style.end_pause
    t = np.arange(int(np.ceil(t_end * fps)) + 1) / fps
    t0 = style.start_pause
    # pelvis progress along the path: midway between the footholds at each heel strike
    knots_t, knots_s, prev_s = [0.0, t0], [0.0, 0.0], 0.0
    for st in steps[:-1]:
        s_here = st.s
        knots_t.append(st.time)
        knots_s.append(0.5 * (prev_s + s_here))
        prev_s = s_here
    knots_t += [steps[-1].time + 0.15, t[-1] + 1.0]
    knots_s += [path.s[-1], path.s[-1]]
    progress = spline_through(knots_t, knots_s, t, smooth=True)
    if np.any(np.diff(progress) < -1e-9):  # a C2 spline overshot: fall back to monotone C1
        progress = PchipInterpolator(knots_t, knots_s)(np.clip(t, 0, knots_t[-1]))
    progress = np.maximum.accumulate(progress)
    xy, heading = path.at(progress)
    heading = gaussian_filter1d(heading, 0.15 * fps, mode="nearest")
    speed = np.gradient(progress) * fps
    vr = np.clip(gaussian_filter1d(speed, 0.2 * fps, mode="nearest") / style.speed, 0.0, 1.0)
    # gait signals: leg phase +1 at a left heel strike, stance side +1 over left single support
    first_swing = steps[0].time - 0.8 / step_rate(style.speed, shape, style)
    leg_t, leg_v = [0.0, t0], [0.0, 0.0]
    side_t, side_v = [0.0, t0 * 0.5], [0.0, 0.0]
    prev_t = first_swing
    for k, st in enumerate(steps):
        ratio = min(1.0, st.length / step0)
        sign = 1.0 if st.foot == 0 else -1.0
        leg_t.append(st.time)
        leg_v.append(sign * ratio if k < len(steps) - 1 else 0.0)
        side_t.append(0.5 * (prev_t + st.time))
        side_v.append(-sign)  # the other foot carries the body during this swing
        prev_t = st.time + 0.2 / step_rate(style.speed, shape, style)
    leg_t.append(t[-1] + 1.0)
    leg_v.append(0.0)
    side_t += [steps[-1].time + 0.3, t[-1] + 1.0]
    side_v += [0.0, 0.0]
    leg, side = spline_through(leg_t, leg_v, t), spline_through(side_t, side_v, t)
    # feet
    holds = [[initial[0]], [initial[1]]]
    for st in steps:
        holds[st.foot].append(st)
    land_times = [st.time for st in steps]
    ankles, pitches, yaws = [], [], []
    for f in range(2):
        contra = []
        for h in holds[f]:  # the first heel strike of the other foot after this hold's landing
            after = [lt for lt, st in zip(land_times, steps, strict=True)
                     if st.foot != f and lt > (h.time if np.isfinite(h.time) else -1.0)]
            contra.append(after[0] if after else t0)
        if holds[f][1:] and holds[f][1] is steps[0]:
            contra[0] = t0  # the very first step starts from standing
        a, p, y = _foot_tracks(holds[f], contra, t, shape, style, step0)
        ankles.append(a)
        pitches.append(p)
        yaws.append(y)
    n_t = len(t)
    left = -np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    pelvis = np.zeros((n_t, 3))
    pelvis[:, :2] = xy + left * (style.sway * side)[:, None]
    zeros = np.zeros(n_t)
    lean = style.trunk_lean * vr
    tracks = PoseTracks(
        pelvis=pelvis, pelvis_yaw=heading - style.pelvis_rotation * leg,
        pelvis_pitch=0.04 + 0.6 * lean, pelvis_roll=style.pelvis_roll * side,
        spine_flex=np.stack([0.2 * lean, 0.2 * lean, 0.1 * lean], axis=-1),
        spine_twist=1.6 * style.pelvis_rotation * leg, spine_side=-0.3 * style.pelvis_roll * side,
        neck_flex=-0.5 * lean, head_flex=0.05 + zeros,
        ankles=np.stack(ankles, axis=1), foot_pitch=np.stack(pitches, axis=1),
        foot_yaw=np.stack(yaws, axis=1),
        shoulder_flex=np.stack([-1, 1], axis=-1) * (style.arm_swing * leg)[:, None] + 0.05,
        shoulder_abd=np.full((n_t, 2), 0.12),
        elbow_flex=style.elbow_bend + 0.5 * style.arm_swing * np.stack(
            [np.maximum(-leg, 0), np.maximum(leg, 0)], axis=-1),
    )
    fwd = forward_of(tracks.pelvis_yaw)
    tracks.knee_pole = np.stack([fwd + forward_of(tracks.foot_yaw[:, f]) for f in range(2)],
                                axis=1)
    # straightest knee: 8 deg standing, the style's value walking, more in double support
    knee_min = (np.radians(8.0) + (style.knee_flex - np.radians(8.0)) * vr
                + np.radians(14.0) * (1.0 - np.abs(side)) * vr)
    z_max = max_pelvis_height(shape, tracks, knee_min)
    tracks.pelvis[:, 2] = lower_envelope(z_max, 0.05 * fps)
    return tracks, steps


def _meta(shape: BodyShape, style: WalkStyle, action: str, **extra) -> dict:
    return {"source": "hsi.synth", "action": action, "style": asdict(style),
            "bone_lengths": shape.lengths.round(5).tolist(),
            "foot_heights": [shape.ankle_height, shape.toe_height], **extra}


def synth_walk(path_xy: np.ndarray, shape: BodyShape, rng: np.random.Generator,
               speed: float | None = None, style: WalkStyle | None = None,
               fps: float = FPS, text: str = "") -> Motion:
    """A walk `Motion` at `fps` along `path_xy` `(N, 2)` (z-up metres): start from standing,
    turns, stop with the feet together. `style` None: `WalkStyle.sample(rng, shape, speed)`."""
    style = WalkStyle.sample(rng, shape, speed) if style is None else style
    tracks, steps = walk_tracks(path_xy, shape, style, fps)
    footsteps = [[s.foot, round(s.time, 4), round(float(s.xy[0]), 4), round(float(s.xy[1]), 4),
                  round(s.yaw, 4)] for s in steps]
    speed = effective_speed(style, float(smooth_path(path_xy).s[-1]))
    return Motion(assemble(shape, tracks), fps, text=text,
                  meta=_meta(shape, style, "walk", footsteps=footsteps, cruise_speed=speed))


def synth_idle(duration: float, shape: BodyShape, rng: np.random.Generator,
               xy: tuple[float, float] = (0.0, 0.0), yaw: float = 0.0,
               fps: float = FPS, text: str = "") -> Motion:
    """Standing still for `duration` s with small seeded weight shifts (pelvis sway of 1-2 cm at
    0.1-0.3 Hz, a little arm, trunk and head motion); the feet stay planted."""
    n_t = max(2, int(round(duration * fps)) + 1)
    t = np.arange(n_t) / fps
    tracks = PoseTracks.standing(shape, n_t, xy, yaw, shape.hip_width * rng.uniform(1.0, 1.4))

    def wave(amp: float) -> np.ndarray:
        f, ph = rng.uniform(0.1, 0.3), rng.uniform(0, 2 * np.pi)
        return amp * np.sin(2 * np.pi * f * t + ph)

    shift = wave(rng.uniform(0.01, 0.02))
    left = -np.array([np.cos(yaw), np.sin(yaw), 0.0])
    tracks.pelvis += shift[:, None] * left
    tracks.pelvis_roll = 2.0 * shift
    tracks.spine_flex += wave(0.02)[:, None] * np.array([0.3, 0.4, 0.3])
    tracks.head_flex += wave(0.05)
    tracks.shoulder_flex += np.stack([wave(0.03), wave(0.03)], axis=-1)
    tracks.elbow_flex += np.stack([wave(0.05), wave(0.05)], axis=-1)
    tracks.pelvis[:, 2] = lower_envelope(
        max_pelvis_height(shape, tracks, np.full(n_t, np.radians(8.0))), 0.05 * fps)
    style = WalkStyle(speed=0.0)
    return Motion(assemble(shape, tracks), fps, text=text,
                  meta=_meta(shape, style, "idle"))


__all__ = ["WalkStyle", "Footstep", "step_rate", "smooth_path", "plan_footsteps",
           "walk_tracks", "synth_walk", "synth_idle", "lower_envelope"]
