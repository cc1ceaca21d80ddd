"""Foot contact cleanup: find where each foot is planted, pin it there with two-bone IK on the
leg, and blend in and out so the leg does not jump. Scene-agnostic: the surface under the feet
is a height per frame and foot joint (a scene's floor and seats, as `hsi` measures them) or
the floor z = 0.

    cleaned = clean_motion(motion)                  # a Motion; the report in meta["foot_cleanup"]
    joints, report = clean_feet(joints, fps)        # the same on a (T, 22, 3) array

The rule (every threshold in `FootCleanupConfig`, configs/cleanup/feet.yaml):
- a foot joint (ankle or toe base) is planted in frame t when it lies less than `height` above
  its support (the contact rule of `msq.metrics.foot_skating`, so the cleanup removes what that
  metric counts) and its horizontal speed, smoothed over `smooth_s`, is below `max_speed` (a
  swing foot passing low is not a contact); gaps up to `gap_s` are closed, contacts shorter
  than `min_contact_s` dropped, and a contact is split where the joint has slid `max_drift`
  from where the piece began (it is re-planted there rather than dragged back over a long
  stretch), at the first such frame where the other foot stands, so the re-plant can be lifted;
- over each piece the joint's ground position (x, y) is pinned to its mean over the piece, its
  height left as it is (a foot still rolls from heel to toe). Where a contact was split the
  joint steps from one pin to the next over a few frames around the split (a re-plant); for
  `blend_s` before and after a contact the pin is blended linearly with the motion's own
  position, overlapping blends of neighbouring contacts averaged by weight. A joint that is
  not pinned follows the other joint's correction, so the foot moves as one; where the toe is
  the firmer pin (heel off) the ankle keeps the foot's length from it;
- a foot that still moves while low after pinning (a swing dragged along the ground, a
  re-plant) is lifted clear of the ground, smoothly, where the other foot keeps the ground
  (`msq.foot_lift`; `lift`, `lift_speed`, `clearance`, `lift_s`); the body is never lifted
  off the ground it stood on, which `airborne` in the report shows (before, after);
- the knee is placed by two-bone IK (`two_bone_ik`) from the unchanged hip, each frame's own
  thigh and shin lengths kept, in the plane of the motion's own knee bend; a pin beyond the
  leg's reach is followed only as far as the leg reaches, at the height asked (`within_reach`,
  counted as `unreached`), so a straightening leg never lifts the foot. The toe keeps its
  frame's ankle-toe length and its goal's height (`place_toe`). Nothing above the hips moves.
- `lock_root` first shifts the whole body horizontally by the mean slide of the planted joints
  (the classic root fix): it removes a slide of the whole body that no leg can absorb, and
  moves the path with it, so it is off by default and wrong for trajectory control.
A motion with no planted frame (lying on a bed, every frame of a jump in the air) comes back
unchanged, and the report says so; so does one the cleanup would make skate more or leave
the ground more (`kept_source`, a guard).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.ndimage import uniform_filter1d

from msq.foot_lift import lift_leg, swing_lifts
from msq.leg_ik import place_toe, two_bone_ik, within_reach
from msq.metrics import airborne, foot_skating
from msq.skeleton import FEET, LEGS

if TYPE_CHECKING:
    from msq.motion import Motion


@dataclass
class FootCleanupConfig:
    height: float = 0.05        # m; a foot this close to its support may be planted
    max_speed: float = 1.5      # m/s; a foot moving faster (smoothed) is swinging, not planted
    smooth_s: float = 0.15      # s; window of the speed's moving average
    min_contact_s: float = 0.1  # s; shorter contacts are dropped
    gap_s: float = 0.1          # s; shorter gaps between two contacts are closed
    blend_s: float = 0.15       # s; linear blend in and out of each pinned stretch
    max_drift: float = 0.3      # m; a contact is split where the foot slid this far (re-planted)
    max_wait_drift: float = 0.45  # m; a re-plant waiting for the other foot goes ahead anyway here
    replant_s: float = 0.1      # s; a re-plant steps from one pin to the next over about this long
    # also move the whole body so planted feet stop sliding (the path changes: not for control)
    lock_root: bool = False
    sole_offset: float = 0.0    # m; the sole lies this far below the foot joints
    # a foot that still moves while low after pinning is a swing: raise it clear of the ground
    lift: bool = True
    lift_speed: float = 0.5     # m/s; a low foot moving faster than this is lifted (the metric's)
    clearance: float = 0.01     # m; a lifted sole clears `height` by this much
    lift_s: float = 0.1         # s; the lift rises and falls over this long

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if name in ("lock_root", "lift"):
                if not isinstance(value, bool):
                    raise ValueError(f"foot cleanup {name}={value!r}: expected true or false")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"foot cleanup {name}={value!r}: expected a number")
            if not np.isfinite(value) or value < 0 or (
                    name in ("height", "max_speed", "max_drift", "lift_speed") and value == 0) or (
                    name == "max_wait_drift" and value < self.max_drift):
                raise ValueError(f"foot cleanup {name}={value}: expected a finite number >= 0 "
                                 "(> 0 for height, max_speed, max_drift and lift_speed; "
                                 "max_wait_drift >= max_drift)")


@dataclass
class FootCleanupReport:
    """What `clean_feet` did (JSON-friendly through `to_dict`)."""

    contact_frames: list[int]            # planted frames per foot joint (msq.skeleton.FEET)
    contacts: list[int]                  # pins per foot joint (contact pieces, `pieces`)
    unreached: int                       # frames where a pinned foot was beyond the leg's reach
    mean_change_mm: float                # mean over all joints and frames of the displacement
    max_change_mm: float
    skating_before: dict[str, float]     # msq.metrics.foot_skating (speed m/s, ratio)
    skating_after: dict[str, float]
    note: str = ""
    root_shift_m: float = 0.0            # lock_root: the largest horizontal shift of the body
    lifted_frames: list[int] = field(default_factory=lambda: [0, 0])  # per leg (left, right)
    max_lift_mm: float = 0.0
    airborne: list[float] = field(default_factory=lambda: [0.0, 0.0])  # msq.metrics.airborne
    kept_source: bool = False            # it would have raised the ratio or airborne: unapplied

    @property
    def changed(self) -> bool:
        return sum(self.contacts) > 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Bool `(T,)` -> [(start, stop)] of its True stretches."""
    edges = np.diff(np.concatenate([[0], np.asarray(mask, np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(),
                    strict=True))


def tidy(mask: np.ndarray, gap: int, shortest: int) -> np.ndarray:
    """Close False gaps of at most `gap` frames between True stretches, then drop True stretches
    shorter than `shortest` frames."""
    out = np.asarray(mask, bool).copy()
    found = runs(out)
    for (_, b), (a2, _) in zip(found[:-1], found[1:], strict=True):
        if a2 - b <= gap:
            out[b:a2] = True
    for a, b in runs(out):
        if b - a < shortest:
            out[a:b] = False
    return out


def foot_contacts(joints: np.ndarray, fps: float, support: np.ndarray | None = None,
                  config: FootCleanupConfig | None = None) -> np.ndarray:
    """Bool `(T, 4)`: the frames each foot joint `msq.skeleton.FEET` (ankles and toe bases) of
    joints `(T, 22, 3)` is planted; `support` `(T, 4)` heights under them (None: z = 0)."""
    cfg = config or FootCleanupConfig()
    level = np.zeros((len(joints), len(FEET))) if support is None else support
    feet = joints[:, list(FEET)]                                              # (T, 4, 3)
    low = (feet[..., 2] - cfg.sole_offset - level) < cfg.height
    step = np.linalg.norm(np.diff(feet[..., :2], axis=0), axis=-1) * fps      # (T-1, 4)
    if len(step) == 0:
        return np.zeros(low.shape, bool)
    speed = np.concatenate([step[:1], (step[1:] + step[:-1]) / 2, step[-1:]])  # per frame
    slow = uniform_filter1d(speed, size=max(1, int(round(cfg.smooth_s * fps))), axis=0,
                            mode="nearest") < cfg.max_speed
    gap, shortest = int(round(cfg.gap_s * fps)), max(1, int(round(cfg.min_contact_s * fps)))
    return np.stack([tidy(c, gap, shortest) for c in (low & slow).T], axis=1)


def pieces(xy: np.ndarray, contact: np.ndarray, max_drift: float,
           splittable: np.ndarray | None = None, max_wait_drift: float | None = None
           ) -> list[tuple[int, int]]:
    """The contact stretches of one joint, each split where the joint has moved more than
    `max_drift` (m) from where the piece began: a foot that slides far is re-planted, not
    dragged back over the whole stretch. `splittable` `(T,)` bool: the frames a split may fall
    on (the other foot on the ground, so the re-plant can be lifted); a split that is due waits
    for the next such frame, or until the joint has moved `max_wait_drift` (a leg cannot hold a
    pin far behind the body)."""
    wait = np.inf if max_wait_drift is None else max_wait_drift
    out = []
    for a, b in runs(contact):
        start = a
        for t in range(a + 1, b):
            drift = np.linalg.norm(xy[t] - xy[start])
            if drift > max_drift and (splittable is None or splittable[t] or drift > wait):
                out.append((start, t))
                start = t
        out.append((start, b))
    return out


def pin_offsets(xy: np.ndarray, contact: np.ndarray, blend: int, max_drift: float,
                hop: int = 1, parts: list[tuple[int, int]] | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """One joint's ground position `(T, 2)` and its contact frames `(T,)` -> (the horizontal
    correction `(T, 2)` that holds it at its mean position over each piece of a contact
    (`pieces`), weight `(T,)` of the pin). Inside a contact the weight is 1; where a contact
    was split, the joint steps from one pin to the next over `2 hop` frames around the split
    (a re-plant: quick, and lifted clear of the ground afterwards where the other foot stands),
    so no pin drifts towards its neighbour. Outside, the weight ramps linearly to 0 over
    `blend` frames on each side; where the ramps of two contacts overlap, their pins are
    averaged by weight, so the foot moves from one to the next over the overlap. `parts`: the
    pieces when already cut (`pieces`), else cut here."""
    frames = len(xy)
    pull, total, weight = np.zeros_like(xy), np.zeros(frames), np.zeros(frames)
    parts = pieces(xy, contact, max_drift) if parts is None else parts
    for a, b in runs(contact):
        mine = [(p, q) for p, q in parts if a <= p < b]
        target = np.concatenate([np.repeat(xy[p:q].mean(axis=0, keepdims=True), q - p, axis=0)
                                 for p, q in mine])                           # (b - a, 2)
        for _, split in mine[:-1]:
            lo, hi = max(a, split - hop), min(b, split + hop)
            start, end = target[split - 1 - a].copy(), target[split - a].copy()
            frac = (np.arange(lo, hi) - lo + 1) / (hi - lo + 1)
            target[lo - a:hi - a] = start + frac[:, None] * (end - start)
        span = np.arange(max(a - blend, 0), min(b + blend, frames))
        w = np.ones(len(span))
        before, after = span < a, span >= b
        w[before] = 1.0 - (a - span[before]) / (blend + 1)
        w[after] = 1.0 - (span[after] - b + 1) / (blend + 1)
        pull[span] += w[:, None] * target[np.clip(span - a, 0, b - a - 1)]
        total[span] += w
        weight[span] = np.maximum(weight[span], w)
    held = total > 0
    offset = np.zeros_like(xy)
    offset[held] = weight[held, None] * (pull[held] / total[held, None] - xy[held])
    return offset, weight


def root_slide(joints: np.ndarray, contact: np.ndarray) -> np.ndarray:
    """The horizontal shift `(T, 2)` of the whole body that cancels the mean slide of the foot
    joints planted over each frame step (`contact` `(T, 4)` from `foot_contacts`)."""
    feet = joints[:, list(FEET), :2]
    both = (contact[1:] & contact[:-1])[..., None]                            # (T-1, 4, 1)
    count = both.sum(axis=1)                                                  # (T-1, 1)
    slide = (np.diff(feet, axis=0) * both).sum(axis=1) / np.maximum(count, 1)
    return np.concatenate([np.zeros((1, 2)), -np.cumsum(slide, axis=0)])


def _pin_leg(joints: np.ndarray, out: np.ndarray, leg: tuple[int, int, int, int],
             contact: np.ndarray, fps: float, cfg: FootCleanupConfig) -> tuple[int, list[int]]:
    """Pin one leg's ankle and toe base over their contacts (`pin_offsets`), the knee by IK;
    writes `out` and returns (the frames where a pin was beyond the leg's reach, the pieces
    of the ankle and of the toe)."""
    hip, knee, ankle, toe = leg
    ca, ct = contact[:, FEET.index(ankle)], contact[:, FEET.index(toe)]
    if not (ca.any() or ct.any()):
        return 0, [0, 0]
    # a re-plant waits for the other foot to stand, so that it can be lifted (msq.foot_lift)
    stand = contact[:, [FEET.index(j) for j in FEET if j not in (ankle, toe)]].any(axis=1)
    splittable = stand & np.r_[stand[:1], stand[:-1]] & np.r_[stand[1:], stand[-1:]]
    blend, hop = int(round(cfg.blend_s * fps)), max(1, int(round(cfg.replant_s * fps / 2)))
    cut = [pieces(joints[:, j, :2], c, cfg.max_drift, splittable, cfg.max_wait_drift)
           for j, c in ((ankle, ca), (toe, ct))]
    da, wa = pin_offsets(joints[:, ankle, :2], ca, blend, cfg.max_drift, hop, cut[0])
    dt, wt = pin_offsets(joints[:, toe, :2], ct, blend, cfg.max_drift, hop, cut[1])
    # a joint that is not pinned follows the other's correction: the foot moves as one
    move_a = da + (1.0 - wa)[:, None] * dt
    move_t = dt + (1.0 - wt)[:, None] * da
    t = np.flatnonzero((wa > 0) | (wt > 0))
    goal_a = joints[t, ankle].copy()
    goal_a[:, :2] += move_a[t]
    goal_t = joints[t, toe].copy()
    goal_t[:, :2] += move_t[t]
    toe_len = np.linalg.norm(joints[t, toe] - joints[t, ankle], axis=-1)
    # where the toe is the more firmly pinned joint (heel off, the foot rolling over its toes)
    # the ankle goes where it keeps the foot's length from the pinned toe, so the toe holds
    toe_first = wt[t] > wa[t]
    heel = goal_a[toe_first] - goal_t[toe_first]
    heel /= np.maximum(np.linalg.norm(heel, axis=-1), 1e-9)[:, None]
    goal_a[toe_first] = goal_t[toe_first] + toe_len[toe_first, None] * heel
    reach = (np.linalg.norm(joints[t, knee] - joints[t, hip], axis=-1)
             + np.linalg.norm(joints[t, ankle] - joints[t, knee], axis=-1) - 2e-5)
    goal_a, short = within_reach(joints[t, hip], joints[t, ankle], goal_a, reach)
    new_knee, new_ankle, _ = two_bone_ik(joints[t, hip], joints[t, knee], joints[t, ankle],
                                         goal_a)
    out[t, knee], out[t, ankle] = new_knee, new_ankle
    out[t, toe] = place_toe(new_ankle, goal_t, toe_len)
    return int((short & (np.maximum(wa, wt)[t] > 0.5)).sum()), [len(c) for c in cut]


def _skating(joints: np.ndarray, fps: float, support: np.ndarray | None, cfg: FootCleanupConfig
             ) -> dict[str, float]:
    s = foot_skating(joints, fps, support, height=cfg.height, sole_offset=cfg.sole_offset)
    return {"speed": s.speed, "ratio": s.ratio}


def _checked(joints: np.ndarray, fps: float, support: np.ndarray | None
             ) -> tuple[np.ndarray, np.ndarray]:
    """The joints as float64 and the support as `(T, 4)` heights (zeros for None), or a
    ValueError that names what is wrong."""
    joints = np.asarray(joints, np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (22, 3):
        raise ValueError(f"foot cleanup: joints must be (T, 22, 3) (msq.skeleton's joints, "
                         f"metres, z-up), got {joints.shape}")
    if not np.isfinite(joints).all():
        raise ValueError("foot cleanup: joints contain NaN or inf")
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.number)) or not (
            np.isfinite(fps) and fps > 0):
        raise ValueError(f"foot cleanup: fps={fps!r}: expected a positive frame rate")
    if len(joints) < 2:
        raise ValueError(f"foot cleanup: {len(joints)} frame(s); a contact needs at least 2")
    if support is not None:
        try:
            support = np.broadcast_to(np.asarray(support, np.float64),
                                      (len(joints), len(FEET))).copy()
        except ValueError:
            raise ValueError(f"foot cleanup: support of shape {np.shape(support)}; expected "
                             f"({len(joints)}, {len(FEET)}) heights under {FEET}, one height "
                             "or None") from None
        if not np.isfinite(support).all():
            raise ValueError("foot cleanup: support heights contain NaN or inf")
    return joints, np.zeros((len(joints), len(FEET))) if support is None else support


def clean_feet(joints: np.ndarray, fps: float, support: np.ndarray | None = None,
               config: FootCleanupConfig | None = None) -> tuple[np.ndarray, FootCleanupReport]:
    """Joints `(T, 22, 3)` (metres, z-up) at `fps` -> (cleaned joints, report); `support`
    `(T, 4)` heights of the surface under the foot joints `msq.skeleton.FEET`, one height, or
    None for the floor z = 0 (module docstring)."""
    cfg = config or FootCleanupConfig()
    joints, support = _checked(joints, fps, support)
    before = _skating(joints, fps, support, cfg)
    air_before = airborne(joints, support, height=cfg.height, sole_offset=cfg.sole_offset)
    source, shift = joints, np.zeros((len(joints), 2))
    if cfg.lock_root:
        shift = root_slide(joints, foot_contacts(joints, fps, support, cfg))
        joints = joints + np.concatenate([shift, np.zeros((len(joints), 1))], axis=1)[:, None]
    contact = foot_contacts(joints, fps, support, cfg)
    out, unreached, pins = joints.copy(), 0, []
    for leg in LEGS:
        short, cut = _pin_leg(joints, out, leg, contact, fps, cfg)
        unreached, pins = unreached + short, pins + cut
    lifted, max_lift = [0, 0], 0.0
    if cfg.lift and contact.any():
        for side, (leg, lift) in enumerate(zip(LEGS, swing_lifts(out, support, fps, cfg),
                                               strict=True)):
            if lift.any():
                lift_leg(out, leg, lift)
                lifted[side], max_lift = int((lift > 0).sum()), max(max_lift, float(lift.max()))
    after = _skating(out, fps, support, cfg)
    air_after = airborne(out, support, height=cfg.height, sole_offset=cfg.sole_offset)
    planted = [int(c.sum()) for c in contact.T]
    note = "" if sum(planted) else ("no ground contact (no foot within "
                                    f"{cfg.height:g} m of its support and slower than "
                                    f"{cfg.max_speed:g} m/s): unchanged")
    # a guard: a cleanup that would skate more, or leave the ground more, is not applied
    kept = after["ratio"] > before["ratio"] or air_after > air_before + 1e-9
    if kept:
        note = (f"the cleanup would have changed the skating ratio {before['ratio']:.3f} -> "
                f"{after['ratio']:.3f} and the airborne share {air_before:.3f} -> "
                f"{air_after:.3f}: unchanged")
        return source.copy(), FootCleanupReport(
            contact_frames=planted, contacts=[0] * len(FEET), unreached=0, mean_change_mm=0.0,
            max_change_mm=0.0, skating_before=before, skating_after=before, note=note,
            kept_source=True, airborne=[air_before, air_before])
    change = np.linalg.norm(out - source, axis=-1) * 1000.0
    return out, FootCleanupReport(
        contact_frames=planted, contacts=pins, unreached=unreached,
        mean_change_mm=float(change.mean()), max_change_mm=float(change.max()),
        skating_before=before, skating_after=after, note=note,
        root_shift_m=float(np.linalg.norm(shift, axis=-1).max()), lifted_frames=lifted,
        max_lift_mm=max_lift * 1000.0, airborne=[air_before, air_after])


def clean_motion(motion: Motion, support: np.ndarray | None = None,
                 config: FootCleanupConfig | None = None) -> Motion:
    """`clean_feet` on a Motion; the report goes to `meta["foot_cleanup"]`."""
    joints, report = clean_feet(motion.joints, motion.fps, support, config)
    return motion.copy(joints=joints.astype(motion.joints.dtype),
                       meta=dict(motion.meta, foot_cleanup=report.to_dict()))


def cleanup_config(overrides: list[str] | None = None) -> FootCleanupConfig:
    """configs/cleanup/feet.yaml with a list of `key=value` overrides."""
    from msq.config import compose

    if isinstance(overrides, str):
        raise ValueError(f"cleanup_config({overrides!r}): expected a list of key=value strings")
    return compose("cleanup/feet", list(overrides or []), FootCleanupConfig)


def summary(report: dict[str, Any]) -> str:
    """One line for a command's output from `meta["foot_cleanup"]`."""
    if report["note"]:
        return f"foot cleanup: {report['note']}"
    return (f"foot cleanup: skating ratio {report['skating_before']['ratio']:.3f} -> "
            f"{report['skating_after']['ratio']:.3f}, mean joint change "
            f"{report['mean_change_mm']:.1f} mm, {sum(report['contacts'])} pins, "
            f"{sum(report.get('lifted_frames', [0]))} foot-frames lifted")
