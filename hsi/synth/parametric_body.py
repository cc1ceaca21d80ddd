"""The synthesis body: a parametric SMPL-22 body posed from time series of angles and targets.

Frames and signs (z-up world, metres): at yaw 0 the body faces +y, its right hand points to +x
and yaw turns counter-clockwise about +z, so the forward direction of yaw `a` is
(-sin a, cos a, 0). Body-local vectors below are written (right, forward, up).

`assemble` places every joint at parent + unit direction * bone length, so bone lengths are
exactly constant. Legs are solved by analytic two-bone IK to world ankle targets: an ankle target
beyond reach is pulled in along the hip -> target line (the ankle then misses its target; use
`reach_violation` to see by how much; the walk synthesis keeps it at zero by deriving the pelvis
height from the leg geometry). Arms follow shoulder/elbow angles, or two-bone IK to wrist targets.

Note on the head: the head joint is a leaf, so its own orientation is not represented by joint
positions; `neck_flex` bends the spine3 -> neck bone and `head_flex` the neck -> head bone.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from msq.skeleton import CANONICAL_BONE_LENGTHS, NUM_JOINTS

# Unit rest directions (right, forward, up) in the parent's frame, for the LEFT side where a side
# matters (the right side mirrors x). They follow SMPL-neutral's rest offsets: hips below and
# beside the pelvis, a lumbar curve (spine1 leans back, spine2 forward), the head joint forward
# of the neck, collars up and out, shoulders mostly out.
_TEMPLATE = {
    1: (-0.60, 0.00, -0.80),   # l_hip from pelvis
    3: (0.00, -0.29, 0.96),    # spine1 from pelvis
    6: (0.00, 0.19, 0.98),     # spine2 from spine1
    9: (0.00, 0.05, 1.00),     # spine3 from spine2
    12: (0.00, -0.16, 0.99),   # neck from spine3
    13: (-0.53, -0.14, 0.84),  # l_collar from spine3
    15: (0.00, 0.49, 0.87),    # head from neck
    16: (-0.93, -0.14, 0.34),  # l_shoulder from l_collar
}
_MIRROR = {2: 1, 14: 13, 17: 16}
MAX_REACH = 0.999  # fraction of l1 + l2 a two-bone chain may stretch to (knee never locks)
HEAD_TOP = 0.10    # the SMPL head joint sits about 0.10 m below the top of the skull


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _template(j: int) -> np.ndarray:
    if j in _MIRROR:
        return _template(_MIRROR[j]) * np.array([-1.0, 1.0, 1.0])
    return _unit(np.array(_TEMPLATE[j], dtype=np.float64))


def rot_x(a: np.ndarray) -> np.ndarray:
    """Rotations `(T, 3, 3)` about +x by angles `(T,)` (right-handed)."""
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([o, z, z, z, c, -s, z, s, c], axis=-1).reshape(*np.shape(a), 3, 3)


def rot_y(a: np.ndarray) -> np.ndarray:
    """Rotations `(T, 3, 3)` about +y by angles `(T,)`."""
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([c, z, s, z, o, z, -s, z, c], axis=-1).reshape(*np.shape(a), 3, 3)


def rot_z(a: np.ndarray) -> np.ndarray:
    """Rotations `(T, 3, 3)` about +z by angles `(T,)`."""
    c, s, o, z = np.cos(a), np.sin(a), np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, z, s, c, z, z, z, o], axis=-1).reshape(*np.shape(a), 3, 3)


def flex_rotation(flex: np.ndarray, twist: np.ndarray, side: np.ndarray) -> np.ndarray:
    """Local rotation `(T, 3, 3)` of a trunk joint: twist about up (+ = towards the left, i.e.
    counter-clockwise), forward bend about the lateral axis (+ = forward), side bend about the
    forward axis (+ = towards the right)."""
    return rot_z(twist) @ rot_x(-flex) @ rot_y(side)


def forward_of(yaw: np.ndarray) -> np.ndarray:
    """Horizontal forward directions `(..., 3)` of yaw angles `(...)`."""
    yaw = np.asarray(yaw, dtype=np.float64)
    return np.stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)], axis=-1)


# -- body shape -------------------------------------------------------------------------------
@dataclass
class BodyShape:
    """Bone lengths `(22,)` in metres (index = child joint, as msq.skeleton; entry 0 unused) and
    the foot geometry: `ankle_height` of the ankle joint and `toe_height` of the foot (toe-base)
    joint above the floor when the foot is flat."""

    lengths: np.ndarray
    ankle_height: float = 0.075
    toe_height: float = 0.02

    def __post_init__(self) -> None:
        self.lengths = np.asarray(self.lengths, dtype=np.float64).reshape(NUM_JOINTS)

    @property
    def thigh(self) -> float:
        return float(self.lengths[4])

    @property
    def shin(self) -> float:
        return float(self.lengths[7])

    @property
    def leg_length(self) -> float:
        """Hip joint to ankle joint, leg straight (m)."""
        return self.thigh + self.shin

    @property
    def hip_drop(self) -> float:
        """Height of the pelvis joint above the hip joints (m)."""
        return float(-self.lengths[1] * _template(1)[2])

    @property
    def hip_width(self) -> float:
        """Distance between the hip joints (m)."""
        return float(2 * self.lengths[1] * -_template(1)[0])

    @property
    def shoulder_width(self) -> float:
        """Distance between the shoulder joints in the rest pose (m)."""
        half = self.lengths[13] * -_template(13)[0] + self.lengths[16] * -_template(16)[0]
        return float(2 * half)

    @property
    def foot_rest_angle(self) -> float:
        """Angle (rad) below horizontal of the ankle -> toe bone of a flat foot."""
        drop = (self.ankle_height - self.toe_height) / self.lengths[10]
        return float(np.arcsin(np.clip(drop, -1.0, 1.0)))

    @property
    def pelvis_height_standing(self) -> float:
        """Pelvis height (m) standing upright with straight legs at the IK reach limit."""
        return self.ankle_height + MAX_REACH * self.leg_length + self.hip_drop

    @property
    def stature(self) -> float:
        """Standing height (m): floor to the top of the head in the rest pose."""
        up = sum(self.lengths[j] * _template(j)[2] for j in (3, 6, 9, 12, 15))
        return float(self.pelvis_height_standing + up + HEAD_TOP)

    def with_stature(self, height: float) -> BodyShape:
        """This body uniformly scaled to stature `height` (the head-top allowance is fixed)."""
        return self.scaled((height - HEAD_TOP) / (self.stature - HEAD_TOP))

    def scaled(self, factor: float) -> BodyShape:
        return BodyShape(self.lengths * factor, self.ankle_height * factor,
                         self.toe_height * factor)

    @classmethod
    def from_height(cls, height: float = 1.70) -> BodyShape:
        """The canonical proportions (msq.skeleton.CANONICAL_BONE_LENGTHS) scaled to `height`."""
        return cls(CANONICAL_BONE_LENGTHS.copy()).with_stature(height)

    @classmethod
    def sample(cls, rng: np.random.Generator, height: float | None = None) -> BodyShape:
        """A seeded random adult: stature uniform in 1.55-1.90 m (or `height`), and independent
        proportion factors (sd): leg/torso ratio (3 %), hip width (6 %), shoulder width (6 %),
        arm length (4 %). The stature is restored exactly after the proportions change."""
        h = float(rng.uniform(1.55, 1.90)) if height is None else float(height)
        lengths = CANONICAL_BONE_LENGTHS.copy()
        leg = np.clip(rng.normal(1.0, 0.03), 0.92, 1.08)
        lengths[[4, 5, 7, 8]] *= leg
        lengths[[3, 6, 9, 12]] /= leg  # longer legs, shorter trunk at the same stature
        lengths[[1, 2]] *= np.clip(rng.normal(1.0, 0.06), 0.85, 1.15)
        lengths[[13, 14, 16, 17]] *= np.clip(rng.normal(1.0, 0.06), 0.85, 1.15)
        lengths[[18, 19, 20, 21]] *= np.clip(rng.normal(1.0, 0.04), 0.9, 1.1)
        return cls(lengths).with_stature(h)


# -- inverse kinematics ------------------------------------------------------------------------
def clamp_reach(root: np.ndarray, target: np.ndarray, l1: float, l2: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """`target` `(T, 3)` pulled into the reach of a two-bone chain at `root` `(T, 3)`: distance
    kept within [|l1 - l2| + 1e-6, MAX_REACH * (l1 + l2)]. Returns (clamped `(T, 3)`, violation
    `(T,)` = metres the target lay beyond the maximum reach, 0 when reachable)."""
    vec = target - root
    dist = np.linalg.norm(vec, axis=-1)
    hi = MAX_REACH * (l1 + l2)
    lo = abs(l1 - l2) + 1e-6
    r = np.clip(dist, lo, hi)
    direction = np.where(dist[..., None] > 1e-9, vec / np.maximum(dist, 1e-12)[..., None],
                         np.array([0.0, 0.0, -1.0]))
    return root + direction * r[..., None], np.maximum(dist - hi, 0.0)


def two_bone_ik(root: np.ndarray, target: np.ndarray, l1: float, l2: float,
                pole: np.ndarray) -> np.ndarray:
    """Middle joint `(T, 3)` of a chain root -> middle -> end with bone lengths `l1`, `l2`, whose
    end reaches `target` `(T, 3)` (clamped as `clamp_reach`). `pole` `(T, 3)` is a DIRECTION
    (not a point): the middle joint bends to the side of the root -> target line that `pole`
    points to (knees: forward; elbows: backward), so the chain never bends the other way.
    Analytic (law of cosines)."""
    root = np.asarray(root, dtype=np.float64)
    end, _ = clamp_reach(root, np.asarray(target, dtype=np.float64), l1, l2)
    d = end - root
    r = np.linalg.norm(d, axis=-1)
    d = d / r[..., None]
    pole = np.broadcast_to(np.asarray(pole, dtype=np.float64), d.shape)
    n = pole - np.sum(pole * d, axis=-1, keepdims=True) * d
    # a pole along the chain gives no side: fall back to any perpendicular (rare, documented)
    bad = np.linalg.norm(n, axis=-1) < 1e-6
    if bad.any():
        alt = np.cross(d[bad], np.array([1.0, 0.0, 0.0]))
        alt[np.linalg.norm(alt, axis=-1) < 1e-6] = np.array([0.0, 1.0, 0.0])
        n[bad] = alt
    n = _unit(n)
    cos_a = np.clip((l1 * l1 + r * r - l2 * l2) / (2 * l1 * r), -1.0, 1.0)
    sin_a = np.sqrt(1.0 - cos_a * cos_a)
    return root + l1 * (cos_a[..., None] * d + sin_a[..., None] * n)


# -- pose tracks ------------------------------------------------------------------------------
@dataclass
class PoseTracks:
    """Time series (T frames) that pose a `BodyShape`; angles in radians.

    pelvis `(T, 3)` world position; pelvis_yaw/pitch/roll `(T,)` (pitch + = tilt forward, roll
    + = left hip up); spine_flex `(T, 3)` forward bend at spine1/2/3 (+ = forward); spine_twist,
    spine_side `(T,)` totals spread evenly over the three spine joints (+ twist = chest turns
    left/counter-clockwise, + side = bend to the right); neck_flex, head_flex `(T,)` (+ = nod
    forward); ankles `(T, 2, 3)` world ankle targets (left, right); foot_pitch `(T, 2)` (+ = toe
    up from flat) and foot_yaw `(T, 2)` world yaw of each foot; knee_pole `(T, 2, 3)` knee bend
    DIRECTIONS or None (pelvis forward); shoulder_flex `(T, 2)` (+ = arm forward), shoulder_abd
    `(T, 2)` (+ = away from the body), elbow_flex `(T, 2)` (+ = forearm forward), in the chest
    (spine3) frame; wrist_targets `(T, 2, 3)` or None: when given, the arms reach these world
    points by two-bone IK with the elbows bending backward and out (`elbow_pole` overrides)."""

    pelvis: np.ndarray
    pelvis_yaw: np.ndarray
    pelvis_pitch: np.ndarray
    pelvis_roll: np.ndarray
    spine_flex: np.ndarray
    spine_twist: np.ndarray
    spine_side: np.ndarray
    neck_flex: np.ndarray
    head_flex: np.ndarray
    ankles: np.ndarray
    foot_pitch: np.ndarray
    foot_yaw: np.ndarray
    shoulder_flex: np.ndarray
    shoulder_abd: np.ndarray
    elbow_flex: np.ndarray
    knee_pole: np.ndarray | None = None
    wrist_targets: np.ndarray | None = None
    elbow_pole: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is not None:
                setattr(self, f.name, np.asarray(value, dtype=np.float64))

    @property
    def num_frames(self) -> int:
        return int(self.pelvis.shape[0])

    def copy(self, **changes: np.ndarray | None) -> PoseTracks:
        out = replace(self, **{f.name: (None if getattr(self, f.name) is None
                                        else getattr(self, f.name).copy())
                               for f in fields(self)})
        return replace(out, **changes) if changes else out

    def slice(self, start: int, stop: int) -> PoseTracks:
        """Frames [start, stop) of every track."""
        return PoseTracks(**{f.name: (None if getattr(self, f.name) is None
                                      else getattr(self, f.name)[start:stop].copy())
                             for f in fields(self)})

    @classmethod
    def concatenate(cls, parts: list[PoseTracks]) -> PoseTracks:
        """Tracks of `parts` one after another (optional tracks must be set in all or none)."""
        out = {}
        for f in fields(cls):
            values = [getattr(p, f.name) for p in parts]
            out[f.name] = None if any(v is None for v in values) else np.concatenate(values)
        return cls(**out)

    @classmethod
    def standing(cls, shape: BodyShape, num_frames: int, xy: tuple[float, float] = (0.0, 0.0),
                 yaw: float = 0.0, stance_width: float | None = None) -> PoseTracks:
        """A neutral upright stand: feet flat under the hips (or `stance_width` apart), knees
        almost straight, arms hanging with a slight bend."""
        t = num_frames
        z = np.zeros(t)
        fwd, right = forward_of(yaw), forward_of(yaw - np.pi / 2)
        width = shape.hip_width if stance_width is None else stance_width
        centre = np.array([xy[0], xy[1], 0.0])
        ankles = np.stack([centre - right * width / 2, centre + right * width / 2])
        ankles[:, 2] = shape.ankle_height
        # a touch of knee bend (about 9 degrees) so the legs are not at the reach limit
        lateral = (width - shape.hip_width) / 2
        height = shape.ankle_height + shape.hip_drop + np.sqrt(
            max((0.997 * shape.leg_length) ** 2 - lateral ** 2, 0.0))
        pelvis = np.tile(centre + np.array([0.0, 0.0, height]), (t, 1)) + fwd * 0.01
        return cls(
            pelvis=pelvis, pelvis_yaw=np.full(t, float(yaw)), pelvis_pitch=z.copy(),
            pelvis_roll=z.copy(), spine_flex=np.zeros((t, 3)), spine_twist=z.copy(),
            spine_side=z.copy(), neck_flex=z.copy(), head_flex=z.copy(),
            ankles=np.tile(ankles, (t, 1, 1)), foot_pitch=np.zeros((t, 2)),
            foot_yaw=np.full((t, 2), float(yaw)), shoulder_flex=np.full((t, 2), 0.05),
            shoulder_abd=np.full((t, 2), 0.12), elbow_flex=np.full((t, 2), 0.25),
        )


# -- assembly -----------------------------------------------------------------------------------
def pelvis_frame(tracks: PoseTracks) -> np.ndarray:
    """World rotation `(T, 3, 3)` of the pelvis: yaw, then forward pitch, then roll."""
    return (rot_z(tracks.pelvis_yaw) @ rot_x(-tracks.pelvis_pitch)
            @ rot_y(tracks.pelvis_roll))


def _hips(shape: BodyShape, tracks: PoseTracks, rp: np.ndarray) -> np.ndarray:
    return np.stack([tracks.pelvis + rp @ (_template(j) * shape.lengths[j]) for j in (1, 2)],
                    axis=1)


def hip_positions(shape: BodyShape, tracks: PoseTracks) -> np.ndarray:
    """World hip joints `(T, 2, 3)` (left, right) of `tracks`."""
    return _hips(shape, tracks, pelvis_frame(tracks))


def leg_span(shape: BodyShape, knee_flex: np.ndarray) -> np.ndarray:
    """Hip-to-ankle distance (m) of a leg whose knee is flexed by `knee_flex` radians."""
    l1, l2 = shape.thigh, shape.shin
    return np.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(knee_flex))


def max_pelvis_height(shape: BodyShape, tracks: PoseTracks, knee_flex: np.ndarray
                      ) -> np.ndarray:
    """Highest pelvis z `(T,)` at which both ankle targets are reached with each knee flexed at
    least `knee_flex` `(T,)` radians, for the tracks' pelvis xy and orientation (their pelvis z
    is ignored). A pelvis at or below it never leaves an ankle target out of reach."""
    hips = hip_positions(shape, tracks)
    offset_z = hips[:, :, 2] - tracks.pelvis[:, None, 2]
    horiz = np.linalg.norm(hips[:, :, :2] - tracks.ankles[:, :, :2], axis=-1)
    span = leg_span(shape, np.asarray(knee_flex, dtype=np.float64))[:, None]
    rise = np.sqrt(np.maximum(span * span - horiz * horiz, 0.0))
    return (tracks.ankles[:, :, 2] + rise - offset_z).min(axis=1)


def reach_violation(shape: BodyShape, tracks: PoseTracks) -> np.ndarray:
    """Metres `(T, 2)` by which each ankle target lies beyond the legs' reach (0 = reachable)."""
    hips = _hips(shape, tracks, pelvis_frame(tracks))
    return np.stack([clamp_reach(hips[:, s], tracks.ankles[:, s], shape.thigh, shape.shin)[1]
                     for s in range(2)], axis=1)


def _arm_direction(flex: np.ndarray, abd: np.ndarray, side: float) -> np.ndarray:
    """Upper-arm directions `(T, 3)` in the chest frame; side -1 = left, +1 = right."""
    ca = np.cos(abd)
    return np.stack([side * np.sin(abd), ca * np.sin(flex), -ca * np.cos(flex)], axis=-1)


def assemble(shape: BodyShape, tracks: PoseTracks) -> np.ndarray:
    """Joints `(T, 22, 3)` float32 in SMPL order from `tracks` on `shape` (see module doc)."""
    L = shape.lengths
    t = tracks.num_frames
    out = np.zeros((t, NUM_JOINTS, 3))
    rp = pelvis_frame(tracks)
    out[:, 0] = tracks.pelvis
    out[:, [1, 2]] = _hips(shape, tracks, rp)
    # trunk: each joint's rotation turns the bone to its child
    third = 1.0 / 3.0
    frame = rp
    out[:, 3] = out[:, 0] + frame @ (_template(3) * L[3])
    for joint, child, k in ((3, 6, 0), (6, 9, 1)):
        frame = frame @ flex_rotation(tracks.spine_flex[:, k], tracks.spine_twist * third,
                                      tracks.spine_side * third)
        out[:, child] = out[:, joint] + frame @ (_template(child) * L[child])
    chest = frame @ flex_rotation(tracks.spine_flex[:, 2], tracks.spine_twist * third,
                                  tracks.spine_side * third)
    zero = np.zeros(t)
    neck_frame = chest @ flex_rotation(tracks.neck_flex, zero, zero)
    out[:, 12] = out[:, 9] + neck_frame @ (_template(12) * L[12])
    head_frame = neck_frame @ flex_rotation(tracks.head_flex, zero, zero)
    out[:, 15] = out[:, 12] + head_frame @ (_template(15) * L[15])
    for collar, shoulder in ((13, 16), (14, 17)):
        out[:, collar] = out[:, 9] + chest @ (_template(collar) * L[collar])
        out[:, shoulder] = out[:, collar] + chest @ (_template(shoulder) * L[shoulder])
    # legs: two-bone IK to the ankle targets, knees towards the pole (default pelvis forward)
    pelvis_fwd = rp[:, :, 1]
    for s, (hip, knee, ankle, toe) in enumerate(((1, 4, 7, 10), (2, 5, 8, 11))):
        pole = pelvis_fwd if tracks.knee_pole is None else tracks.knee_pole[:, s]
        end, _ = clamp_reach(out[:, hip], tracks.ankles[:, s], L[knee], L[ankle])
        out[:, knee] = two_bone_ik(out[:, hip], end, L[knee], L[ankle], pole)
        out[:, ankle] = out[:, knee] + L[ankle] * _unit(end - out[:, knee])
        below = shape.foot_rest_angle - tracks.foot_pitch[:, s]
        yaw = tracks.foot_yaw[:, s]
        toe_dir = np.stack([-np.sin(yaw) * np.cos(below), np.cos(yaw) * np.cos(below),
                            -np.sin(below)], axis=-1)
        out[:, toe] = out[:, ankle] + L[toe] * toe_dir
    # arms: angles in the chest frame, or IK to wrist targets
    for s, (shoulder, elbow, wrist) in enumerate(((16, 18, 20), (17, 19, 21))):
        side = -1.0 if s == 0 else 1.0
        if tracks.wrist_targets is not None:
            if tracks.elbow_pole is not None:
                pole = tracks.elbow_pole[:, s]
            else:  # backward and a little outward, in the chest frame
                pole = chest @ _unit(np.array([side * 0.5, -1.0, -0.2]))
            end, _ = clamp_reach(out[:, shoulder], tracks.wrist_targets[:, s], L[elbow],
                                 L[wrist])
            out[:, elbow] = two_bone_ik(out[:, shoulder], end, L[elbow], L[wrist], pole)
            out[:, wrist] = out[:, elbow] + L[wrist] * _unit(end - out[:, elbow])
            continue
        upper = _arm_direction(tracks.shoulder_flex[:, s], tracks.shoulder_abd[:, s], side)
        # forearm: rotate the upper-arm direction towards the chest's forward by elbow_flex
        ref = np.where(np.abs(upper[:, 1:2]) > 0.999, np.array([0.0, 0.0, 1.0]),
                       np.array([0.0, 1.0, 0.0]))
        perp = _unit(ref - np.sum(ref * upper, axis=-1, keepdims=True) * upper)
        e = tracks.elbow_flex[:, s][:, None]
        fore = np.cos(e) * upper + np.sin(e) * perp
        out[:, elbow] = out[:, shoulder] + L[elbow] * np.einsum("tij,tj->ti", chest, upper)
        out[:, wrist] = out[:, elbow] + L[wrist] * np.einsum("tij,tj->ti", chest, fore)
    return out.astype(np.float32)


# the joint-limit checks live in hsi.synth.quality (pure functions of joints); re-exported here
from hsi.synth.quality import (  # noqa: E402, F401
    ELBOW_MAX_DEG,
    HYPEREXTENSION_TOL_DEG,
    KNEE_MAX_DEG,
    elbow_flexion,
    joint_limits_ok,
    knee_flexion,
)
