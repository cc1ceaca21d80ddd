"""Realism measurements of sitting down, standing up and getting up from lying, on real takes and
on synthetic motions, and the sit/lie section of `tools/bench_synth_realism.py`.

Everything here works on joints `(T, 22, 3)` (z-up metres, SMPL order) at any frame rate; the
signals are smoothed with a Gaussian of `SMOOTH_S` seconds first, so 30 fps synthesis and 60/120
fps mocap are measured alike.

Definitions (the same for real and synthetic motions):
- trunk pitch: the angle of pelvis -> neck from vertical, signed in the body's sagittal plane
  (forward, i.e. towards the belly, positive; lying on the back is about -90 degrees). The body's
  forward is `(l_hip - r_hip) x z`, which stays defined when lying (the hips side by side).
- knee flexion: 180 degrees minus the hip-knee-ankle angle (0 = straight leg).
- seated interval: the contiguous frames around the lowest pelvis height whose pelvis lies within
  `max(0.05, 0.25 * excursion)` m of that minimum (the excursion is the whole take's pelvis range;
  the tolerance swallows the small re-seating bounce of 19_14).
- descent / rise duration: 10-90 % time of the pelvis height between the standing level before
  (after) the seated interval and the seated median level; a rise time, robust to how long the
  person stands still before or after.
- peak lean during the descent: over the descent window; during the rise: from 0.6 s before the
  rise's 10 % point (the forward "momentum" phase precedes seat-off) to its 90 % point.
- pelvis above the seat: with a known seat height, pelvis z minus it. For a real take the seat is
  not in the data: it is estimated as the seated hip-joint height minus `H_POINT_CLEARANCE`
  (the hip-joint centre of a seated adult sits about 8-10 cm above a firm seat: the SAE J826
  H-point manikin, and sitting height ~0.52 x stature minus the vertex-to-hip distance). Only the
  pelvis-to-hip part of the real figure is therefore measured; the clearance is an assumption,
  which the synthesis uses too (`hsi.synth.sit.HIP_CLEARANCE`).
- trunk raise (getting up from lying): 10-90 % time of the trunk pitch from the lying level to
  vertical (0 degrees).
- skeleton offset: upright, the CMU skeleton reads more forward lean than the synthesis body in
  the same activity (the CMU neck joint sits further forward of its root); lying flat both read
  the same. The bench subtracts that offset (`lean_offset`, measured at run time on the walking
  takes; figures: README, "The data engine") from the real upright leans (descent, rise, seated,
  the stand after getting up) before comparing.
- compared in the bench with tolerances: durations +-25 %, angles +-8 degrees, heights +-3 cm
  around the real values (one take each: its measurement spread and the variation between
  people are not in the data). Not compared: the heights above the lying surface and the final
  pelvis rise of 140_09, which lies on the floor (a squat, then a stand from the floor) while
  the synthesis lies on a mattress and stands from its edge; the synthetic pelvis sits above its
  lumbar joint when lying (the SMPL-like lumbar curve), the CMU root level with it, and the
  synthetic head rests on a pillow.

Real takes (../shared/data/cmu, SOURCES.md) and their true frame rates (`REAL_FPS`):
- 19_14 (runs, sits down, stands up; the header says 120): 60 fps. At 120 fps its run would have
  a ground contact of 0.14-0.17 s per step, a swing of 0.25-0.29 s and a cadence of 4.8 steps/s
  at 1.9 m/s, i.e. sprinting contact and swing times at jogging speed, which no runner shows; at
  60 fps it is a slow jog: contact 0.28-0.33 s, swing 0.5-0.58 s, a ~50 ms flight, 2.4 steps/s,
  0.95 m/s, and the rise from the seat takes 1.7 s (1.0-2.5 s in sit-to-stand studies) instead
  of 0.85 s.
- 140_09 (lying on the back, rising to a crouched stand): 120 fps (HumanML3D's 0..136 at 20 fps).
- 74_12 (seated on a high support throughout): 60 fps (KIT's 5.033 s); it adds a relaxed seated
  posture (upright trunk) beside 19_14's hunched one.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import gaussian_filter1d

from msq.motion import Motion
from msq.skeleton import JOINT_INDEX as J

SMOOTH_S = 0.05
H_POINT_CLEARANCE = 0.085  # m, hip-joint centre above a firm seat (see the module docstring)
REAL_FPS = {"19_14": 60.0, "140_09": 120.0, "74_12": 60.0}


# -- signals --------------------------------------------------------------------------------------
def smooth(x: np.ndarray, fps: float, sigma_s: float = SMOOTH_S) -> np.ndarray:
    """Gaussian smoothing along axis 0 (`(T, ...)` -> same shape), sigma in seconds."""
    sigma = sigma_s * fps
    return gaussian_filter1d(np.asarray(x, np.float64), sigma, axis=0, mode="nearest") \
        if sigma > 0.3 else np.asarray(x, np.float64)


def body_forward(joints: np.ndarray) -> np.ndarray:
    """Unit forward `(T, 3)` of the pelvis: `(l_hip - r_hip) x z`, horizontal."""
    across = joints[:, J["l_hip"]] - joints[:, J["r_hip"]]
    fwd = np.cross(across, [0.0, 0.0, 1.0])
    fwd[:, 2] = 0.0
    return fwd / np.maximum(np.linalg.norm(fwd, axis=1, keepdims=True), 1e-9)


def trunk_pitch(joints: np.ndarray) -> np.ndarray:
    """Signed trunk angle `(T,)` in degrees: pelvis -> neck from vertical, forward positive."""
    joints = np.asarray(joints, np.float64)
    v = joints[:, J["neck"]] - joints[:, J["pelvis"]]
    ahead = (v * body_forward(joints)).sum(1)
    return np.degrees(np.arctan2(ahead, v[:, 2]))


def _angle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    u, v = a - b, c - b
    cos = (u * v).sum(-1) / np.maximum(np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1),
                                       1e-12)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def knee_flexion(joints: np.ndarray) -> np.ndarray:
    """Knee flexion `(T, 2)` (left, right) in degrees, 0 = straight."""
    j = np.asarray(joints, np.float64)
    return np.stack([180.0 - _angle(j[:, J[f"{s}_hip"]], j[:, J[f"{s}_knee"]],
                                    j[:, J[f"{s}_ankle"]]) for s in "lr"], axis=1)


def transition_time(x: np.ndarray, fps: float, i0: int, i1: int, a: float, b: float
                    ) -> tuple[float, float, float]:
    """10-90 % time (s) of signal `x` `(T,)` going from level `a` to level `b` inside frames
    `[i0, i1]`: `(duration, t10, t90)` in seconds from frame 0 (sub-frame, linear), NaNs when the
    signal never reaches 90 % there."""
    nan = (math.nan, math.nan, math.nan)
    if i1 <= i0 or abs(b - a) < 1e-6:
        return nan
    f = (np.asarray(x[i0:i1 + 1], np.float64) - a) / (b - a)
    above = np.flatnonzero(f >= 0.9)
    if len(above) == 0 or above[0] == 0:
        return nan
    k90 = int(above[0])
    below = np.flatnonzero(f[:k90] <= 0.1)
    if len(below) == 0:
        return nan
    k10 = int(below[-1])

    def cross(k: int, level: float) -> float:  # fractional frame where f crosses `level`
        d = f[k + 1] - f[k]
        return k + (level - f[k]) / d if abs(d) > 1e-12 else float(k)

    t10 = (i0 + cross(k10, 0.1)) / fps
    t90 = (i0 + cross(k90 - 1, 0.9)) / fps
    return t90 - t10, t10, t90


# -- sit down / stand up --------------------------------------------------------------------------
@dataclass
class SitStandMetrics:
    """What `measure_sit_stand` finds; NaN where a phase is absent (no descent in a stand-up)."""

    descent_s: float
    rise_s: float
    peak_lean_descent_deg: float
    peak_lean_rise_deg: float
    seated_lean_deg: float
    seated_lean_p10_deg: float  # spread of the lean over the seated frames
    seated_lean_p90_deg: float
    seated_knee_deg: float  # mean of both knees
    pelvis_above_seat_m: float
    seat_height_m: float
    seat_estimated: bool

    def as_dict(self) -> dict[str, float | bool]:
        return asdict(self)


def seated_interval(z: np.ndarray) -> tuple[int, int]:
    """First and last frame of the seated interval of pelvis heights `z` `(T,)`."""
    i_lo = int(np.argmin(z))
    tol = max(0.05, 0.25 * float(z.max() - z[i_lo]))
    low = z <= z[i_lo] + tol
    s0, s1 = i_lo, i_lo
    while s0 > 0 and low[s0 - 1]:
        s0 -= 1
    while s1 < len(z) - 1 and low[s1 + 1]:
        s1 += 1
    return s0, s1


def measure_sit_stand(joints: np.ndarray, fps: float, seat_height: float | None = None
                      ) -> SitStandMetrics:
    """Sit-down / stand-up figures of one motion `(T, 22, 3)` (either phase or both)."""
    j = smooth(np.asarray(joints, np.float64), fps)
    z = j[:, J["pelvis"], 2]
    pitch = trunk_pitch(j)
    s0, s1 = seated_interval(z)
    mid = slice(s0 + (s1 - s0) // 5, s1 - (s1 - s0) // 5 + 1)
    z_seat = float(np.median(z[mid]))
    nan = math.nan
    descent = (nan, nan, nan)
    if s0 > 0 and z[:s0].max() > z_seat + 0.1:
        top = int(np.argmax(z[:s0]))
        descent = transition_time(z, fps, top, s1, float(z[top]), z_seat)
    rise = (nan, nan, nan)
    if s1 < len(z) - 1 and z[s1:].max() > z_seat + 0.1:
        top = s1 + int(np.argmax(z[s1:]))
        rise = transition_time(z, fps, s0, top, z_seat, float(z[top]))

    def window_max(x: np.ndarray, t0: float, t1: float) -> float:
        if not np.isfinite(t0):
            return nan
        a, b = max(0, int(t0 * fps)), min(len(x) - 1, int(math.ceil(t1 * fps)))
        return float(x[a:b + 1].max()) if b >= a else nan

    lean_d = window_max(pitch, descent[1] - 0.3, descent[2] + 0.2)
    lean_r = window_max(pitch, rise[1] - 0.6, rise[2])
    hips = j[mid][:, [J["l_hip"], J["r_hip"]], 2].mean()
    estimated = seat_height is None
    seat = float(hips - H_POINT_CLEARANCE) if estimated else float(seat_height)
    return SitStandMetrics(
        descent_s=float(descent[0]), rise_s=float(rise[0]), peak_lean_descent_deg=lean_d,
        peak_lean_rise_deg=lean_r,
        seated_lean_deg=float(np.median(pitch[mid])),
        seated_lean_p10_deg=float(np.percentile(pitch[mid], 10)),
        seated_lean_p90_deg=float(np.percentile(pitch[mid], 90)),
        seated_knee_deg=float(knee_flexion(j[mid]).mean()),
        pelvis_above_seat_m=z_seat - seat, seat_height_m=seat, seat_estimated=estimated)


# -- getting up from lying ------------------------------------------------------------------------
@dataclass
class LieRiseMetrics:
    """What `measure_lie_rise` finds on a motion that starts lying on the back."""

    lying_pitch_deg: float
    trunk_raise_s: float  # 10-90 % of the pitch from lying to vertical
    trunk_raise_peak_rate: float  # deg/s
    peak_forward_lean_deg: float  # after the trunk is up (the stand-up's lean)
    pelvis_rise_s: float  # 10-90 % of the final pelvis rise
    total_s: float  # from the trunk raise's 10 % point to the pelvis rise's 90 % point
    lying_pelvis_above_m: float  # pelvis above the lying surface
    lying_head_above_m: float

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def measure_lie_rise(joints: np.ndarray, fps: float, surface_height: float = 0.0
                     ) -> LieRiseMetrics:
    """Get-up figures of one motion `(T, 22, 3)` that starts lying on the back on a surface at
    `surface_height` (0 for the floor; real takes use their floor, the lowest foot joint)."""
    j = smooth(np.asarray(joints, np.float64), fps)
    pitch = trunk_pitch(j)
    z = j[:, J["pelvis"], 2]
    lying = np.flatnonzero(pitch < -70.0)
    nan = math.nan
    if len(lying) == 0:
        return LieRiseMetrics(*([nan] * 8))
    first = np.flatnonzero(pitch[lying[0]:] > -70.0)
    end_lie = lying[0] + (int(first[0]) if len(first) else len(lying))
    lie = slice(lying[0], max(lying[0] + 1, end_lie))
    a = float(np.median(pitch[lie]))
    up = np.flatnonzero(pitch[end_lie:] >= 0.0)
    i_up = end_lie + (int(up[0]) if len(up) else len(pitch) - 1 - end_lie)
    raise_ = transition_time(pitch, fps, lie.start, i_up, a, 0.0)
    rate = np.gradient(pitch) * fps
    k10 = int(raise_[1] * fps) if np.isfinite(raise_[1]) else lie.stop
    k90 = int(math.ceil(raise_[2] * fps)) if np.isfinite(raise_[2]) else i_up
    peak_rate = float(rate[k10:k90 + 1].max()) if k90 >= k10 else nan
    after = slice(i_up, len(pitch))
    lean = float(pitch[after].max()) if i_up < len(pitch) else nan
    # the final rise: from the last pelvis minimum after the trunk is up to the final height
    low = i_up + int(np.argmin(z[i_up:])) if i_up < len(z) else len(z) - 1
    rise = transition_time(z, fps, low, len(z) - 1, float(z[low]), float(z[low:].max()))
    total = rise[2] - raise_[1] if np.isfinite(rise[2]) and np.isfinite(raise_[1]) else nan
    return LieRiseMetrics(
        lying_pitch_deg=a, trunk_raise_s=raise_[0], trunk_raise_peak_rate=peak_rate,
        peak_forward_lean_deg=lean, pelvis_rise_s=rise[0], total_s=total,
        lying_pelvis_above_m=float(np.median(z[lie])) - surface_height,
        lying_head_above_m=float(np.median(j[lie, J["head"], 2])) - surface_height)


# -- real takes and the bench section -------------------------------------------------------------
def load_real(cmu_dir: str | Path, take: str) -> Motion:
    """A real take of ../shared/data/cmu at its true rate (`REAL_FPS`, module docstring)."""
    from msq.io import load_bvh

    return load_bvh(Path(cmu_dir) / f"{take}.bvh", fps=REAL_FPS[take])


# (key, label, unit, scale, decimals, tolerance in printed units, relative?)
SIT_ROWS = (
    ("descent_s", "descent, pelvis 10-90 %", "s", 1.0, 2, 0.25, True),
    ("rise_s", "rise, pelvis 10-90 %", "s", 1.0, 2, 0.25, True),
    ("peak_lean_descent_deg", "peak trunk lean, descent", "deg", 1.0, 0, 8.0, False),
    ("peak_lean_rise_deg", "peak trunk lean, rise", "deg", 1.0, 0, 8.0, False),
    ("seated_lean_deg", "trunk lean seated (median)", "deg", 1.0, 0, 8.0, False),
    ("seated_knee_deg", "knee flexion seated", "deg", 1.0, 0, 8.0, False),
    ("pelvis_above_seat_m", "pelvis above the seat", "cm", 100.0, 1, 3.0, False),
)
LIE_ROWS = (
    ("lying_pitch_deg", "trunk pitch lying", "deg", 1.0, 0, 8.0, False),
    ("trunk_raise_s", "trunk raise, pitch 10-90 % to vertical", "s", 1.0, 2, 0.25, True),
    ("trunk_raise_peak_rate", "trunk raise, peak rate", "deg/s", 1.0, 0, 0.25, True),
    ("peak_forward_lean_deg", "peak forward lean after the raise", "deg", 1.0, 0, 8.0, False),
    ("pelvis_rise_s", "pelvis rise to standing, 10-90 %", "s", 1.0, 2, None, True),
    ("total_s", "trunk raise 10 % -> standing 90 %", "s", 1.0, 2, 0.25, True),
    ("lying_pelvis_above_m", "pelvis above the lying surface", "cm", 100.0, 1, None, False),
    ("lying_head_above_m", "head joint above the lying surface", "cm", 100.0, 1, None, False),
)
SEAT_KINDS = ("chair", "armchair", "sofa", "stool", "bench", "toilet")
# trunk angles of upright postures, shifted by the skeletons' difference in upright walking
LEAN_KEYS = ("peak_lean_descent_deg", "peak_lean_rise_deg", "seated_lean_deg",
             "seated_lean_p10_deg", "seated_lean_p90_deg", "peak_forward_lean_deg")


def lean_offset(cmu_dir: str | Path, n: int = 3) -> float:
    """Degrees by which the CMU skeleton reads more forward-leaning than the synthesis body in
    the same upright activity: median trunk pitch of the real walks 131_01 / 131_02 minus that
    of `n` synthetic straight walks. The CMU neck joint sits further forward of its root; the
    difference vanishes when lying flat (140_09 and the synthesis both read -87 degrees), so it
    is a matter of the upright spine shape, and only upright-posture leans are shifted."""
    from hsi.synth.parametric_body import BodyShape
    from hsi.synth.walk import synth_walk
    from msq.io import load_bvh

    real = [np.median(trunk_pitch(load_bvh(Path(cmu_dir) / f"{t}.bvh").joints))
            for t in ("131_01", "131_02")]
    synth = []
    for i in range(n):
        rng = np.random.default_rng([7, i])
        m = synth_walk(np.array([[0.0, 0.0], [0.0, 4.0]]), BodyShape.sample(rng), rng)
        synth.append(np.median(trunk_pitch(m.joints)))
    return float(np.mean(real) - np.mean(synth))


def synthetic_sits(n: int, seed: int) -> list[tuple[Motion, float]]:
    """`n` seeded sit-down + 1 s seated + stand-up motions on sampled seats: (motion, seat
    height)."""
    from hsi.synth.parametric_body import BodyShape
    from hsi.synth.sit import plan_sit, synth_sit_down, synth_stand_up
    from scenes.furniture import sample_params, support_surface

    out = []
    for i in range(n):
        rng = np.random.default_rng([seed, 5, i])
        kind = SEAT_KINDS[i % len(SEAT_KINDS)]
        params = sample_params(kind, rng)
        sup = [s for s in support_surface(kind, params) if s.action == "sit"][0]
        shape = BodyShape.sample(rng)
        arm = params.get("arm_height") if kind in ("armchair", "sofa") else None
        plan = plan_sit(sup, shape, rng, armrest_height=arm)
        down = synth_sit_down(sup, shape, rng, plan=plan, hold_s=1.0)
        up = synth_stand_up(sup, shape, rng, plan=plan, hold_s=0.0)
        joints = np.concatenate([down.joints, up.joints[1:]])
        out.append((down.copy(joints=joints, meta={**down.meta, "action": "sit+stand"}),
                    sup.height))
    return out


def synthetic_get_ups(n: int, seed: int) -> list[tuple[Motion, Motion, float]]:
    """`n` seeded (lie-down, get-up, surface height) on sampled beds and sofas."""
    from hsi.synth.lie import plan_lie, synth_get_up, synth_lie_down
    from hsi.synth.parametric_body import BodyShape
    from scenes.furniture import sample_params, support_surface

    out = []
    for i in range(n):
        rng = np.random.default_rng([seed, 6, i])
        kind = ("bed", "sofa")[i % 2]
        sup = [s for s in support_surface(kind, sample_params(kind, rng)) if s.action == "lie"][0]
        shape = BodyShape.sample(rng)
        plan = plan_lie(sup, shape, rng)
        out.append((synth_lie_down(sup, shape, rng, plan=plan),
                    synth_get_up(sup, shape, rng, plan=plan), sup.height))
    return out


def _fmt(v: float, scale: float, dec: int) -> str:
    return "n/a" if not np.isfinite(v) else f"{v * scale:.{dec}f}"


def _rows(spec, synth: list[dict], real: dict[str, dict]) -> list[list[str]]:
    rows = []
    for key, label, unit, scale, dec, tol, rel in spec:
        vals = np.array([m[key] for m in synth], float)
        med = float(np.nanmedian(vals))
        row = [f"{label} ({unit})", _fmt(med, scale, dec),
               f"{_fmt(np.nanpercentile(vals, 10), scale, dec)} - "
               f"{_fmt(np.nanpercentile(vals, 90), scale, dec)}"]
        ref = [r[k] for r in real.values()
               for k in (key, key.replace("_deg", "_p10_deg"), key.replace("_deg", "_p90_deg"))
               if np.isfinite(r.get(k, np.nan))]
        row += [_fmt(r.get(key, np.nan), scale, dec) for r in real.values()]
        if tol is None or not ref:
            row.append("not compared (module docstrings)")
        else:
            lo, hi = min(ref) * scale, max(ref) * scale
            lo, hi = (lo * (1 - tol), hi * (1 + tol)) if rel else (lo - tol, hi + tol)
            ok = lo <= med * scale <= hi
            row.append(f"{'yes' if ok else 'NO'} ({lo:.{dec}f} .. {hi:.{dec}f})")
        rows.append(row)
    return rows


def sit_lie_tables(cmu_dir: str | Path | None, n: int = 12, seed: int = 0) -> list[tuple]:
    """The bench section: sit/stand realism vs 19_14 (and 74_12 seated), get-up realism vs
    140_09, and the quality checks over every generated motion; `(title, header, rows)`."""
    from hsi.synth.quality import check_motion

    sits = synthetic_sits(n, seed)
    lies = synthetic_get_ups(n, seed)
    s_m = [measure_sit_stand(m.joints, m.fps, seat_height=h).as_dict() for m, h in sits]
    l_m = [measure_lie_rise(g.joints, g.fps, surface_height=h).as_dict() for _, g, h in lies]
    real_s: dict[str, dict] = {}
    offset = 0.0
    real_l: dict[str, dict] = {}
    if cmu_dir is not None and Path(cmu_dir).is_dir():
        for take in ("19_14", "74_12"):
            m = load_real(cmu_dir, take)
            real_s[take] = measure_sit_stand(m.joints, m.fps).as_dict()
        real_s["74_12"]["seated_knee_deg"] = math.nan  # its feet hang: not comparable
        m = load_real(cmu_dir, "140_09")
        real_l["140_09"] = measure_lie_rise(m.joints, m.fps).as_dict()
        offset = lean_offset(cmu_dir)
        for r in (*real_s.values(), *real_l.values()):
            for k in LEAN_KEYS:
                if k in r:
                    r[k] -= offset
    within = "synthetic median within the real range (+- tolerance)"
    note = f", real leans - {offset:.1f} deg (skeleton offset)" if real_s else ""
    head = ["metric", f"synthetic median (n={n})", "synthetic p10 - p90"]
    tables = [
        ("sit down / stand up: synthetic vs CMU 19_14 (60 fps) and 74_12 (seated only)" + note,
         head + [f"real {t}" for t in real_s] + [within], _rows(SIT_ROWS, s_m, real_s)),
        ("getting up from lying: synthetic (bed / sofa) vs CMU 140_09 (floor, 120 fps)" + note,
         head + [f"real {t}" for t in real_l] + [within], _rows(LIE_ROWS, l_m, real_l)),
    ]
    motions = [m for m, _ in sits] + [x for d, g, _ in lies for x in (d, g)]
    reports = [check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
               for m in motions]
    q = [["motions checked", "", str(len(reports))],
         ["bone length std, max (mm)", "< 1", f"{max(r.bone_std_max for r in reports) * 1e3:.4f}"],
         ["planted foot |h|, max (cm)", "<= 2",
          f"{max(r.planted_height_max for r in reports) * 100:.2f}"],
         ["sliding per stance, max (cm)", "< 3",
          f"{max(r.sliding_max for r in reports) * 100:.2f}"],
         ["knee flexion range (deg)", "[-2, 150]",
          f"{min(r.limits['knee_min_deg'] for r in reports):.0f} .. "
          f"{max(r.limits['knee_max_deg'] for r in reports):.0f}"],
         ["elbow flexion range (deg)", "[-2, 150]",
          f"{min(r.limits['elbow_min_deg'] for r in reports):.0f} .. "
          f"{max(r.limits['elbow_max_deg'] for r in reports):.0f}"],
         ["max joint acceleration (m/s^2)", "<= 110",
          f"{max(r.acceleration_max for r in reports):.1f}"],
         ["motions passing every check", str(len(reports)), str(sum(r.passed for r in reports))]]
    tables.append(("sit / lie quality checks (sit+stand, lie-down, get-up motions)",
                   ["check", "threshold", "value"], q))
    return tables
