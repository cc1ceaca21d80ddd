"""Quality and realism measures of synthesised (or captured) motion: pure functions of joints.

Feet. A foot's "sole height" at a frame is min(ankle z - ankle_height, toe z - toe_height) - floor,
where ankle_height and toe_height are the heights of the ankle and foot (toe-base) joints above
the floor when the foot stands flat (`hsi.synth.parametric_body.BodyShape`; the synthesis writes
them into `Motion.meta["foot_heights"]`). A foot joint is in contact when it is within
`CONTACT_HEIGHT` of its flat level and slower than `CONTACT_SPEED`; a foot is in contact when
either joint is, and a stance is a run of contact frames. "Planted height" is the sole height in
contact frames. Sliding of a stance is the horizontal drift of each foot joint over the stance
frames where that joint itself is down (its own height within `DOWN_HEIGHT` of flat), from its
first such frame; the worse of ankle and toe. Rolling over the heel and toe therefore counts only
the small drift of a pivoting joint, as it should.

Joint limits: signed knee and elbow flexion (`knee_flexion`, `elbow_flexion`) within
[-HYPEREXTENSION_TOL_DEG, KNEE_MAX_DEG / ELBOW_MAX_DEG]; `hsi.synth.parametric_body` re-exports
them.

Acceleration bound. `MAX_ACCELERATION` (m/s^2, any joint, second differences at 30 fps) is the
99th percentile of the per-frame maximum joint acceleration of the real CMU walking takes 131_01
and 131_02 resampled to 30 fps: 119.8 and 113.1 m/s^2 (tools/bench_synth_realism.py prints
them); we take the lower, rounded down to 110 m/s^2, and require the synthetic maximum (not its
99th percentile) to stay below it, so a velocity jump at a phase join fails.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from msq.skeleton import bone_lengths

BONE_STD_MAX = 0.001      # m, per bone over the clip
PLANTED_HEIGHT_MAX = 0.02  # m, |sole height| while in contact
SLIDING_MAX = 0.03        # m, per stance
MAX_ACCELERATION = 110.0  # m/s^2, see the module docstring
CONTACT_HEIGHT = 0.03     # m
CONTACT_SPEED = 0.30      # m/s
DOWN_HEIGHT = 0.02        # m
DEFAULT_FOOT_HEIGHTS = (0.075, 0.02)  # the 1.70 m BodyShape's ankle and toe heights

_FEET = ((7, 10), (8, 11))  # (ankle, toe) of the left and right foot


# -- joint limits -----------------------------------------------------------------------------
def _unit_vec(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


KNEE_MAX_DEG = 150.0
ELBOW_MAX_DEG = 150.0
HYPEREXTENSION_TOL_DEG = 2.0


def knee_flexion(joints: np.ndarray) -> np.ndarray:
    """Signed knee flexion `(T, 2)` in degrees (left, right): the angle between thigh and shin,
    positive when the shin folds backward about the body's lateral (hip to hip) axis, negative
    for a knee bent the wrong way (hyperextended)."""
    j = np.asarray(joints, dtype=np.float64)
    lateral = _unit_vec(j[:, 2] - j[:, 1])  # towards the right
    out = []
    for hip, knee, ankle in ((1, 4, 7), (2, 5, 8)):
        thigh, shin = j[:, knee] - j[:, hip], j[:, ankle] - j[:, knee]
        cross = np.sum(np.cross(thigh, shin) * lateral, axis=-1)
        out.append(np.degrees(np.arctan2(-cross, np.sum(thigh * shin, axis=-1))))
    return np.stack(out, axis=1)


def elbow_flexion(joints: np.ndarray) -> np.ndarray:
    """Signed elbow flexion `(T, 2)` in degrees: the angle between upper arm and forearm,
    negative when the forearm bends towards the back of the body (the chest's backward-down
    side, measured from the shoulders' across vector and the spine3 -> neck up vector)."""
    j = np.asarray(joints, dtype=np.float64)
    across = _unit_vec(j[:, 17] - j[:, 16])
    up = _unit_vec(j[:, 12] - j[:, 9])
    fwd = _unit_vec(np.cross(up, across))
    good = _unit_vec(fwd + up)  # an elbow bends the forearm to the front or up, never back-down
    out = []
    for shoulder, elbow, wrist in ((16, 18, 20), (17, 19, 21)):
        upper, fore = _unit_vec(j[:, elbow] - j[:, shoulder]), _unit_vec(j[:, wrist] - j[:, elbow])
        angle = np.degrees(np.arccos(np.clip(np.sum(upper * fore, axis=-1), -1, 1)))
        perp = fore - np.sum(fore * upper, axis=-1, keepdims=True) * upper
        sign = np.where(np.sum(perp * good, axis=-1) < 0, -1.0, 1.0)
        out.append(np.where(angle < 3.0, angle, angle * sign))  # near straight: no side
    return np.stack(out, axis=1)


def joint_limits_ok(joints: np.ndarray, *, knee_max: float = KNEE_MAX_DEG,
                    elbow_max: float = ELBOW_MAX_DEG,
                    tol: float = HYPEREXTENSION_TOL_DEG) -> dict[str, float | bool]:
    """Knee and elbow limit check of joints `(T, 22, 3)`: signed flexion within [-tol, max]
    degrees. Returns ok flags, the extreme angles and the number of violating frames."""
    knee, elbow = knee_flexion(joints), elbow_flexion(joints)
    knee_bad = (knee < -tol) | (knee > knee_max)
    elbow_bad = (elbow < -tol) | (elbow > elbow_max)
    return {
        "ok": bool(not knee_bad.any() and not elbow_bad.any()),
        "knee_ok": bool(not knee_bad.any()), "elbow_ok": bool(not elbow_bad.any()),
        "knee_min_deg": float(knee.min()), "knee_max_deg": float(knee.max()),
        "elbow_min_deg": float(elbow.min()), "elbow_max_deg": float(elbow.max()),
        "knee_bad_frames": int(knee_bad.any(axis=1).sum()),
        "elbow_bad_frames": int(elbow_bad.any(axis=1).sum()),
    }


def bone_length_std(joints: np.ndarray) -> np.ndarray:
    """Standard deviation over frames `(22,)` of each bone's length (entry 0 unused)."""
    return bone_lengths(np.asarray(joints, dtype=np.float64)).std(axis=0)


def _speed(x: np.ndarray, fps: float) -> np.ndarray:
    """Speeds `(T, ...)` of positions `(T, ..., 3)` by central differences (one-sided at ends)."""
    if len(x) < 2:
        return np.zeros(x.shape[:-1])
    return np.linalg.norm(np.gradient(x, axis=0), axis=-1) * fps


def joint_heights(joints: np.ndarray, foot_heights=DEFAULT_FOOT_HEIGHTS,
                  floor: float = 0.0) -> np.ndarray:
    """Heights `(T, 2, 2)` (foot, [ankle, toe]) of the foot joints above their flat-foot level."""
    j = np.asarray(joints, dtype=np.float64)
    offs = np.asarray(foot_heights, dtype=np.float64)
    return np.stack([j[:, list(f), 2] - offs - floor for f in _FEET], axis=1)


def sole_heights(joints: np.ndarray, foot_heights=DEFAULT_FOOT_HEIGHTS,
                 floor: float = 0.0) -> np.ndarray:
    """Sole height `(T, 2)` of each foot (left, right); see the module docstring."""
    return joint_heights(joints, foot_heights, floor).min(axis=-1)


def joint_contacts(joints: np.ndarray, fps: float, foot_heights=DEFAULT_FOOT_HEIGHTS,
                   floor: float = 0.0, height: float = CONTACT_HEIGHT,
                   speed: float = CONTACT_SPEED) -> np.ndarray:
    """Contact flags `(T, 2, 2)` (foot, [ankle, toe]): the joint is within `height` of its
    flat-foot level and slower than `speed`."""
    j = np.asarray(joints, dtype=np.float64)
    spd = np.stack([_speed(j[:, list(f)], fps) for f in _FEET], axis=1)
    return (joint_heights(j, foot_heights, floor) < height) & (spd < speed)


def foot_contacts(joints: np.ndarray, fps: float, foot_heights=DEFAULT_FOOT_HEIGHTS,
                  floor: float = 0.0, height: float = CONTACT_HEIGHT,
                  speed: float = CONTACT_SPEED) -> np.ndarray:
    """Contact flags `(T, 2)` bool: the ankle or the toe of the foot is in contact."""
    return joint_contacts(joints, fps, foot_heights, floor, height, speed).any(axis=-1)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index pairs of the True runs of a 1-D bool array."""
    m = np.concatenate([[False], np.asarray(mask, dtype=bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[::2].tolist(), edges[1::2].tolist(), strict=True))


def stance_sliding(joints: np.ndarray, contacts: np.ndarray, foot_heights=DEFAULT_FOOT_HEIGHTS,
                   floor: float = 0.0, down: float = DOWN_HEIGHT
                   ) -> list[tuple[int, int, int, float]]:
    """Per stance (foot, start, stop, drift m): horizontal drift of the planted joints."""
    j = np.asarray(joints, dtype=np.float64)
    heights = joint_heights(j, foot_heights, floor)
    out = []
    for s, joint_pair in enumerate(_FEET):
        for a, b in runs(contacts[:, s]):
            drift = 0.0
            for k, jj in enumerate(joint_pair):
                idx = a + np.flatnonzero(heights[a:b, s, k] < down)
                if len(idx) > 1:
                    xy = j[idx, jj, :2]
                    drift = max(drift, float(np.linalg.norm(xy - xy[0], axis=-1).max()))
            out.append((s, a, b, drift))
    return out


def accelerations(joints: np.ndarray, fps: float) -> np.ndarray:
    """Per-frame maximum joint acceleration `(T - 2,)` (m/s^2) by second differences."""
    j = np.asarray(joints, dtype=np.float64)
    if len(j) < 3:
        return np.zeros(0)
    return np.linalg.norm(np.diff(j, 2, axis=0), axis=-1).max(axis=-1) * fps * fps


def jerks(joints: np.ndarray, fps: float) -> np.ndarray:
    """Per-frame maximum joint jerk `(T - 3,)` (m/s^3) by third differences."""
    j = np.asarray(joints, dtype=np.float64)
    if len(j) < 4:
        return np.zeros(0)
    return np.linalg.norm(np.diff(j, 3, axis=0), axis=-1).max(axis=-1) * fps ** 3


@dataclass
class QualityReport:
    """Figures of `check_motion`; `passed` is True when `failures` is empty."""

    bone_std_max: float
    planted_height_max: float
    sliding_max: float
    num_stances: int
    acceleration_max: float
    acceleration_p99: float
    jerk_max: float
    limits: dict
    failures: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.failures

    def summary(self) -> str:
        state = "PASS" if self.passed else "FAIL: " + "; ".join(self.failures)
        return (f"bone std {self.bone_std_max * 1e3:.3f} mm, planted |h| "
                f"{self.planted_height_max * 100:.2f} cm, sliding {self.sliding_max * 100:.2f} cm"
                f" ({self.num_stances} stances), knee {self.limits['knee_min_deg']:.0f}.."
                f"{self.limits['knee_max_deg']:.0f} deg, elbow {self.limits['elbow_min_deg']:.0f}"
                f"..{self.limits['elbow_max_deg']:.0f} deg, acc max "
                f"{self.acceleration_max:.1f} m/s^2 -> {state}")


def check_motion(joints: np.ndarray, fps: float, *, foot_heights=DEFAULT_FOOT_HEIGHTS,
                 floor: float = 0.0, max_acceleration: float = MAX_ACCELERATION,
                 require_contacts: bool = False) -> QualityReport:
    """All quality measures of joints `(T, 22, 3)` against the issue's thresholds (module doc).
    `require_contacts`: also fail when no stance is found, or the lowest sole of the clip is
    more than 2 cm off the floor (a floating clip; contacts count from `CONTACT_HEIGHT` = 3 cm
    down, so a clip floating higher has no contacts to check otherwise)."""
    j = np.asarray(joints, dtype=np.float64)
    contacts = foot_contacts(j, fps, foot_heights, floor)
    soles = sole_heights(j, foot_heights, floor)
    planted = float(np.abs(soles[contacts]).max()) if contacts.any() else 0.0
    stances = stance_sliding(j, contacts, foot_heights, floor)
    sliding = max((s[3] for s in stances), default=0.0)
    acc, jerk = accelerations(j, fps), jerks(j, fps)
    report = QualityReport(
        bone_std_max=float(bone_length_std(j)[1:].max()), planted_height_max=planted,
        sliding_max=sliding, num_stances=len(stances),
        acceleration_max=float(acc.max()) if len(acc) else 0.0,
        acceleration_p99=float(np.percentile(acc, 99)) if len(acc) else 0.0,
        jerk_max=float(jerk.max()) if len(jerk) else 0.0, limits=joint_limits_ok(j),
    )
    f = report.failures
    if report.bone_std_max >= BONE_STD_MAX:
        f.append(f"bone length std {report.bone_std_max * 1e3:.2f} mm >= 1 mm")
    if planted > PLANTED_HEIGHT_MAX:
        f.append(f"planted foot {planted * 100:.1f} cm from the floor > 2 cm")
    if sliding >= SLIDING_MAX:
        f.append(f"foot sliding {sliding * 100:.1f} cm in a stance >= 3 cm")
    if not report.limits["knee_ok"]:
        f.append(f"knee limits violated in {report.limits['knee_bad_frames']} frames")
    if not report.limits["elbow_ok"]:
        f.append(f"elbow limits violated in {report.limits['elbow_bad_frames']} frames")
    if report.acceleration_max > max_acceleration:
        f.append(f"acceleration {report.acceleration_max:.0f} m/s^2 > {max_acceleration:.0f}")
    lowest = float(soles.min()) if len(soles) else 0.0
    if require_contacts and (not stances or abs(lowest) > PLANTED_HEIGHT_MAX):
        f.append(f"no foot contact found (lowest sole {lowest * 100:.1f} cm above the floor)")
    return report


# -- gait realism measures (tools/bench_synth_realism.py) -------------------------------------
def _smooth(x: np.ndarray, width: int) -> np.ndarray:
    """Moving average over `width` frames along axis 0, edges padded by repetition."""
    if width <= 1 or len(x) < 2:
        return np.asarray(x, dtype=np.float64)
    pad = width // 2
    xp = np.concatenate([np.repeat(x[:1], pad, 0), x, np.repeat(x[-1:], width - 1 - pad, 0)])
    kernel = np.ones(width) / width
    return np.apply_along_axis(lambda v: np.convolve(v, kernel, mode="valid"), 0, xp)


def walking_phase(joints: np.ndarray, fps: float, min_speed: float = 0.15
                  ) -> tuple[int, int]:
    """[start, stop) of the longest run of frames that walk: pelvis horizontal speed (1 s
    average) above max(`min_speed`, half its peak), pelvis at least 90 % of its median height
    (so a crouch or a sit is not called walking)."""
    j = np.asarray(joints, dtype=np.float64)
    speed = _smooth(_speed(j[:, 0, :2][:, None].repeat(1, 1), fps)[:, 0], int(round(fps)))
    z = j[:, 0, 2]
    mask = (speed > max(min_speed, 0.5 * speed.max())) & (z > 0.9 * np.median(z))
    spans = runs(mask)
    if not spans:
        raise ValueError("no walking phase: the pelvis never moves faster than "
                         f"{min_speed} m/s")
    return max(spans, key=lambda ab: ab[1] - ab[0])


def estimate_foot_heights(joints: np.ndarray, fps: float) -> tuple[float, float]:
    """(ankle, toe) flat-foot heights of a captured take: the 10th percentile height of each
    joint over the frames where it is slow (< CONTACT_SPEED), both feet pooled."""
    j = np.asarray(joints, dtype=np.float64)
    out = []
    for k in range(2):
        idx = [f[k] for f in _FEET]
        z, spd = j[:, idx, 2], _speed(j[:, idx], fps)
        slow = spd < CONTACT_SPEED
        out.append(float(np.percentile(z[slow] if slow.any() else z, 10)))
    return out[0], out[1]


def thigh_angles(joints: np.ndarray) -> np.ndarray:
    """Hip flexion proxy `(T, 2)` in degrees: the thigh's angle from the vertical in the body's
    sagittal plane (forward = up x hip-to-hip), + = thigh forward (flexion)."""
    j = np.asarray(joints, dtype=np.float64)
    across = j[:, 2] - j[:, 1]
    fwd = np.cross(np.array([0.0, 0.0, 1.0]), across)
    fwd /= np.maximum(np.linalg.norm(fwd, axis=-1, keepdims=True), 1e-12)
    out = []
    for hip, knee in ((1, 4), (2, 5)):
        thigh = j[:, knee] - j[:, hip]
        out.append(np.degrees(np.arctan2(np.sum(thigh * fwd, axis=-1), -thigh[:, 2])))
    return np.stack(out, axis=1)


def _crossings(x: np.ndarray, band: float) -> list[int]:
    """Frames where `x` `(T,)` changes sign, with hysteresis: it must leave the +-`band` zone
    on the other side before the next crossing counts."""
    out, state = [], 0
    for i, v in enumerate(x):
        new = 1 if v > band else (-1 if v < -band else state)
        if state and new != state:
            # the crossing is where x passes zero between the two band exits
            k = i
            while k > 0 and np.sign(x[k - 1]) == np.sign(v):
                k -= 1
            out.append(k)
        state = new
    return out


def gait_metrics(joints: np.ndarray, fps: float, foot_heights=None,
                 phase: tuple[int, int] | None = None) -> dict[str, float]:
    """Gait figures of the walking phase (`walking_phase` unless given) of joints `(T, 22, 3)`:
    speed (m/s, pelvis horizontal, mean), cadence (steps/min: one step each time the thighs pass
    each other, i.e. a zero crossing of the left - right `thigh_angles` with 3 deg hysteresis;
    robust where foot contacts are not, as in the shuffling 131_02), step_length (m, speed /
    step rate), knee_swing_max and
    knee_stance_min (deg, medians over swings and stances), hip_range (deg, median per-stride
    range of `thigh_angles`), pelvis_osc (m, median peak-to-peak pelvis height per step, after
    removing the 1 s trend), toe_clearance (m, toe height above its flat level at mid-swing,
    median) and ankle_lift (m, peak ankle height above flat per swing, median).
    `foot_heights` None: estimated from the take (`estimate_foot_heights`)."""
    j = np.asarray(joints, dtype=np.float64)
    a, b = walking_phase(j, fps) if phase is None else phase
    heights = estimate_foot_heights(j[a:b], fps) if foot_heights is None else foot_heights
    contacts = foot_contacts(j, fps, heights)
    gap = max(1, int(round(0.07 * fps)))  # no real swing is this short: a flicker of a contact
    for s in range(2):
        for x, y in runs(~contacts[:, s]):
            if y - x <= gap and x > 0 and y < len(j):
                contacts[x:y, s] = True
    knee, thigh = knee_flexion(j), thigh_angles(j)
    lifted = joint_heights(j, heights)
    strikes, swings, stance_min = [], [], []
    for s in range(2):
        spans = [(x, y) for x, y in runs(contacts[:, s]) if y > a and x < b]
        strikes.append([x for x, _ in spans if a <= x < b])
        stance_min += [knee[x:y, s].min() for x, y in spans if a <= x and y <= b]
        swings += [(s, y0, x1) for (_, y0), (x1, _) in zip(spans[:-1], spans[1:], strict=True)
                   if a <= y0 and x1 <= b and x1 > y0]
    crossings = _crossings(thigh[a:b, 0] - thigh[a:b, 1], 3.0)
    step_time = (float(crossings[-1] - crossings[0]) / (len(crossings) - 1) / fps
                 if len(crossings) >= 3 else float("nan"))
    stride = 2.0 * step_time
    speed = float(np.linalg.norm(np.gradient(j[a:b, 0, :2], axis=0), axis=-1).mean() * fps)
    hip_ranges = [np.ptp(thigh[x:y, s]) for s, st in enumerate(strikes)
                  for x, y in zip(st[:-1], st[1:], strict=True)]
    z = j[:, 0, 2] - _smooth(j[:, 0, 2], int(round(fps)))
    all_strikes = sorted(x for st in strikes for x in st)
    osc = [np.ptp(z[x:y + 1]) for x, y in zip(all_strikes[:-1], all_strikes[1:], strict=True)]
    nan = float("nan")

    def med(values: list) -> float:
        return float(np.median(values)) if len(values) else nan

    return {
        "speed": speed, "cadence": 120.0 / stride if stride == stride else nan,
        "step_length": speed * stride / 2.0,
        "knee_swing_max": med([knee[x:y, s].max() for s, x, y in swings]),
        "knee_stance_min": med(stance_min), "hip_range": med(hip_ranges),
        "pelvis_osc": med(osc),
        "toe_clearance": med([lifted[(x + y) // 2, s, 1] for s, x, y in swings]),
        "ankle_lift": med([lifted[x:y, s, 0].max() for s, x, y in swings]),
        "frames": float(b - a),
    }
