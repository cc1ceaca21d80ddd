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
  stretch);
- over each piece the joint's ground position (x, y) is pinned to its mean over the piece, its
  height left as it is (a foot still rolls from heel to toe); for `blend_s` before and after
  the pin is blended linearly with the motion's own position, and overlapping blends of
  neighbouring pieces are averaged by weight. A joint that is not pinned follows the other
  joint's correction, so the foot moves as one;
- the knee is placed by two-bone IK (`two_bone_ik`) from the unchanged hip, each frame's own
  thigh and shin lengths kept, in the plane of the motion's own knee bend; a target beyond the
  leg's reach is approached along the hip-target line (counted as `unreached`). The toe keeps
  its frame's ankle-toe length. Nothing above the hips moves.
- `lock_root` first shifts the whole body horizontally by the mean slide of the planted joints
  (the classic root fix): it removes a slide of the whole body that no leg can absorb, and
  moves the path with it, so it is off by default and wrong for trajectory control.
A motion with no planted frame (lying on a bed, every frame of a jump in the air) comes back
unchanged, and the report says so.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy.ndimage import uniform_filter1d

from msq.metrics import foot_skating
from msq.skeleton import FEET, JOINT_INDEX

if TYPE_CHECKING:
    from msq.motion import Motion

#: (hip, knee, ankle, toe base) of each leg, left then right
LEGS: tuple[tuple[int, int, int, int], ...] = tuple(
    tuple(JOINT_INDEX[f"{side}_{name}"] for name in ("hip", "knee", "ankle", "foot"))
    for side in ("l", "r"))


@dataclass
class FootCleanupConfig:
    height: float = 0.05        # m; a foot this close to its support may be planted
    max_speed: float = 1.5      # m/s; a foot moving faster (smoothed) is swinging, not planted
    smooth_s: float = 0.15      # s; window of the speed's moving average
    min_contact_s: float = 0.1  # s; shorter contacts are dropped
    gap_s: float = 0.1          # s; shorter gaps between two contacts are closed
    blend_s: float = 0.15       # s; linear blend in and out of each pinned stretch
    max_drift: float = 0.2      # m; a contact is split where the foot slid this far (re-planted)
    # also move the whole body so planted feet stop sliding (the path changes: not for control)
    lock_root: bool = False
    sole_offset: float = 0.0    # m; the sole lies this far below the foot joints

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if name == "lock_root":
                if not isinstance(value, bool):
                    raise ValueError(f"foot cleanup lock_root={value!r}: expected true or false")
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"foot cleanup {name}={value!r}: expected a number")
            if not np.isfinite(value) or value < 0 or (name in ("height", "max_speed", "max_drift")
                                                        and value == 0):
                raise ValueError(f"foot cleanup {name}={value}: expected a finite number >= 0 "
                                 "(> 0 for height, max_speed and max_drift)")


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


def two_bone_ik(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray,
                eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Place a leg's knee and ankle so the ankle reaches `target`, all `(N, 3)`: the hip stays,
    the thigh |knee - hip| and shin |ankle - knee| keep their lengths, the knee bends in the
    plane of the given knee. Returns (knee, ankle, reached `(N,)` bool); an unreachable target
    is approached along the hip-target line (leg straight, or folded for one too close)."""
    thigh = np.linalg.norm(knee - hip, axis=-1)
    shin = np.linalg.norm(ankle - knee, axis=-1)
    to = target - hip
    dist = np.linalg.norm(to, axis=-1)
    axis = to / np.maximum(dist, eps)[:, None]
    lo, hi = np.abs(thigh - shin) + 1e-5, thigh + shin - 1e-5
    reach = np.clip(dist, lo, hi)
    reached = (dist >= lo - 1e-9) & (dist <= hi + 1e-9)
    bend = knee - hip
    pole = bend - (bend * axis).sum(-1, keepdims=True) * axis
    norm = np.linalg.norm(pole, axis=-1)
    flat = norm < 1e-6  # a straight leg along the axis: keep the bend of the given shin instead
    if flat.any():
        alt = (ankle - hip)[flat]
        alt = alt - (alt * axis[flat]).sum(-1, keepdims=True) * axis[flat]
        pole[flat], norm[flat] = alt, np.linalg.norm(alt, axis=-1)
    pole = pole / np.maximum(norm, eps)[:, None]
    along = (thigh ** 2 - shin ** 2 + reach ** 2) / (2 * reach)
    across = np.sqrt(np.maximum(thigh ** 2 - along ** 2, 0.0))
    new_knee = hip + along[:, None] * axis + across[:, None] * pole
    return new_knee, hip + reach[:, None] * axis, reached


def pieces(xy: np.ndarray, contact: np.ndarray, max_drift: float) -> list[tuple[int, int]]:
    """The contact stretches of one joint, each split where the joint has moved more than
    `max_drift` (m) from where the piece began: a foot that slides far is re-planted, not
    dragged back over the whole stretch."""
    out = []
    for a, b in runs(contact):
        start = a
        for t in range(a + 1, b):
            if np.linalg.norm(xy[t] - xy[start]) > max_drift:
                out.append((start, t))
                start = t
        out.append((start, b))
    return out


def pin_offsets(xy: np.ndarray, contact: np.ndarray, blend: int, max_drift: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """One joint's ground position `(T, 2)` and its contact frames `(T,)` -> (the horizontal
    correction `(T, 2)` that holds it at its mean position over each piece of a contact
    (`pieces`), weight `(T,)` of the pin). A piece's weight is 1 inside it and ramps linearly
    to 0 over `blend` frames on each side; where ramps overlap (neighbouring pieces), the pins
    are averaged by weight, so the foot moves from one pin to the next over the overlap."""
    frames = len(xy)
    pull, total, weight = np.zeros_like(xy), np.zeros(frames), np.zeros(frames)
    for a, b in pieces(xy, contact, max_drift):
        pin = xy[a:b].mean(axis=0)
        span = np.arange(max(a - blend, 0), min(b + blend, frames))
        w = np.ones(len(span))
        before, after = span < a, span >= b
        w[before] = 1.0 - (a - span[before]) / (blend + 1)
        w[after] = 1.0 - (span[after] - b + 1) / (blend + 1)
        pull[span] += w[:, None] * pin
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


def _skating(joints: np.ndarray, fps: float, support: np.ndarray | None, cfg: FootCleanupConfig
             ) -> dict[str, float]:
    s = foot_skating(joints, fps, support, height=cfg.height, sole_offset=cfg.sole_offset)
    return {"speed": s.speed, "ratio": s.ratio}


def clean_feet(joints: np.ndarray, fps: float, support: np.ndarray | None = None,
               config: FootCleanupConfig | None = None) -> tuple[np.ndarray, FootCleanupReport]:
    """Joints `(T, 22, 3)` (metres, z-up) at `fps` -> (cleaned joints, report); `support`
    `(T, 4)` heights of the surface under the foot joints `msq.skeleton.FEET`, one height, or
    None for the floor z = 0 (module docstring)."""
    cfg = config or FootCleanupConfig()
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
    before = _skating(joints, fps, support, cfg)
    source, shift = joints, np.zeros((len(joints), 2))
    if cfg.lock_root:
        shift = root_slide(joints, foot_contacts(joints, fps, support, cfg))
        joints = joints + np.concatenate([shift, np.zeros((len(joints), 1))], axis=1)[:, None]
    contact = foot_contacts(joints, fps, support, cfg)
    out, unreached = joints.copy(), 0
    blend = int(round(cfg.blend_s * fps))
    for hip, knee, ankle, toe in LEGS:
        ca, ct = contact[:, FEET.index(ankle)], contact[:, FEET.index(toe)]
        if not (ca.any() or ct.any()):
            continue
        da, wa = pin_offsets(joints[:, ankle, :2], ca, blend, cfg.max_drift)
        dt, wt = pin_offsets(joints[:, toe, :2], ct, blend, cfg.max_drift)
        # a joint that is not pinned follows the other's correction: the foot moves as one
        move_a = da + (1.0 - wa)[:, None] * dt
        move_t = dt + (1.0 - wt)[:, None] * da
        t = np.flatnonzero((wa > 0) | (wt > 0))
        goal_a = joints[t, ankle].copy()
        goal_a[:, :2] += move_a[t]
        goal_t = joints[t, toe].copy()
        goal_t[:, :2] += move_t[t]
        new_knee, new_ankle, reached = two_bone_ik(joints[t, hip], joints[t, knee],
                                                   joints[t, ankle], goal_a)
        unreached += int((~reached & (np.maximum(wa, wt)[t] > 0.5)).sum())
        toe_len = np.linalg.norm(joints[t, toe] - joints[t, ankle], axis=-1)
        toward = goal_t - new_ankle
        toward /= np.maximum(np.linalg.norm(toward, axis=-1), 1e-9)[:, None]
        out[t, knee], out[t, ankle] = new_knee, new_ankle
        out[t, toe] = new_ankle + toe_len[:, None] * toward
    change = np.linalg.norm(out - source, axis=-1) * 1000.0
    planted = [int(c.sum()) for c in contact.T]
    report = FootCleanupReport(
        contact_frames=planted,
        contacts=[len(pieces(joints[:, j, :2], c, cfg.max_drift)) for j, c in zip(FEET, contact.T,
                                                                                strict=True)],
        unreached=unreached,
        mean_change_mm=float(change.mean()), max_change_mm=float(change.max()),
        skating_before=before, skating_after=_skating(out, fps, support, cfg),
        note="" if sum(planted) else "no ground contact (no foot within "
        f"{cfg.height:g} m of its support and slower than {cfg.max_speed:g} m/s): unchanged",
        root_shift_m=float(np.linalg.norm(shift, axis=-1).max()))
    return out, report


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
            f"{report['mean_change_mm']:.1f} mm, {sum(report['contacts'])} pins")
