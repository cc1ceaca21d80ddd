"""HumanML3D's 263-d motion features (Guo et al., CVPR 2022), from joints and back.

Per frame t (the features have one frame fewer than the joints, since they hold velocities):

    [0]        root angular velocity about the vertical axis (half-angle per frame, radians)
    [1:3]      root linear velocity in x and z, in the root's facing frame
    [3]        root height
    [4:67]     joints 1..21 relative to the root's floor projection, in its facing frame (ric)
    [67:193]   joints 1..21 rotations, 6-D (HumanML3D's chain scheme, from IK)
    [193:259]  joints 0..21 velocities in the facing frame
    [259:263]  foot contacts of l_ankle, l_foot, r_ankle, r_foot (0/1)

Canonical frame inside the features: y-up, the first frame's root at the origin on the floor,
facing +z (HumanML3D's); `encode` takes and `decode` returns joints in the project's z-up world
frame (msq.axes), where canonical motions face +y.

Differences from the reference scripts, deliberate: the target body is this project's
`skeleton.CANONICAL_BONE_LENGTHS` (HumanML3D's reference subject is not distributed); root heading
quaternions are made sign-continuous before differencing, which fixes the wrong angular velocity
the reference code produces when the heading crosses 180 degrees; the contact threshold scales
with the frame rate so that it means the same speed at any fps (it equals HumanML3D's 0.002 at
20 fps).
"""

from __future__ import annotations

import numpy as np

from msq.axes import yup_to_zup, zup_to_yup
from msq.kinematics import chain_rotations
from msq.motion import validate_joints
from msq.representation.base import Representation
from msq.rotation import qbetween, qinv, qmul, qrot, quat_to_cont6d, qyaw
from msq.skeleton import (
    CANONICAL_BONE_LENGTHS,
    FACE_JOINTS,
    FOOT_LEFT,
    FOOT_RIGHT,
    NUM_JOINTS,
    PARENTS,
    RAW_OFFSETS,
)

UP = np.array([0.0, 1.0, 0.0])
FORWARD = np.array([0.0, 0.0, 1.0])
# feature layout: (name, first channel, stop)
LAYOUT = {
    "root_rot_vel": (0, 1),
    "root_lin_vel": (1, 3),
    "root_height": (3, 4),
    "ric": (4, 67),
    "rot6d": (67, 193),
    "local_vel": (193, 259),
    "foot_contact": (259, 263),
}


def _channel_joint() -> np.ndarray:
    owner = np.zeros(263, dtype=np.int64)  # root channels 0..3 -> pelvis
    owner[4:67] = np.repeat(np.arange(1, NUM_JOINTS), 3)
    owner[67:193] = np.repeat(np.arange(1, NUM_JOINTS), 6)
    owner[193:259] = np.repeat(np.arange(NUM_JOINTS), 3)
    owner[259:263] = FOOT_LEFT + FOOT_RIGHT
    return owner


def leg_scale(joints: np.ndarray, bone_lengths: np.ndarray = CANONICAL_BONE_LENGTHS) -> float:
    """The factor `uniform_skeleton` scales the root trajectory of joints `(T, 22, 3)` by: the
    target body's leg length over the motion's (median over frames)."""
    src_leg = np.median(
        np.linalg.norm(joints[:, 5] - joints[:, 2], axis=-1)
        + np.linalg.norm(joints[:, 8] - joints[:, 5], axis=-1)
    )
    return float((bone_lengths[5] + bone_lengths[8]) / max(src_leg, 1e-8))


def uniform_skeleton(joints: np.ndarray, bone_lengths: np.ndarray = CANONICAL_BONE_LENGTHS
                     ) -> np.ndarray:
    """Retarget joints `(T, 22, 3)` to the body with `bone_lengths` `(22,)`, keeping every bone's
    direction; the root trajectory is scaled by the ratio of leg lengths, as HumanML3D does."""
    scale = leg_scale(joints, bone_lengths)
    out = np.empty_like(joints)
    out[:, 0] = joints[:, 0] * scale
    for j in range(1, NUM_JOINTS):
        p = PARENTS[j]
        bone = joints[:, j] - joints[:, p]
        norm = np.linalg.norm(bone, axis=-1, keepdims=True)
        # a zero-length source bone has no direction: take the rest-pose one
        direction = np.where(norm > 1e-9, bone / np.maximum(norm, 1e-12), RAW_OFFSETS[j])
        out[:, j] = out[:, p] + direction * bone_lengths[j]
    return out


def facing_quat(joints: np.ndarray) -> np.ndarray:
    """Per-frame heading `(T, 4)`: the rotation about y taking the body's forward direction
    (perpendicular to the hips and shoulders axis, horizontal) to +z, i.e. world -> facing frame.
    Sign-continuous over time."""
    r_hip, l_hip, r_sh, l_sh = FACE_JOINTS
    across = (joints[:, r_hip] - joints[:, l_hip]) + (joints[:, r_sh] - joints[:, l_sh])
    forward = np.cross(UP, across)
    forward[:, 1] = 0.0
    q = qbetween(forward, np.broadcast_to(FORWARD, forward.shape))
    # q and -q are the same rotation; keep neighbours on the same side so differences are small
    flips = np.concatenate([[1.0], np.sign(np.sum(q[1:] * q[:-1], axis=-1) + 1e-12)])
    return q * np.cumprod(flips)[:, None]


def canonical_positions(joints_yup: np.ndarray) -> np.ndarray:
    """HumanML3D's canonicalisation of y-up joints `(T, 22, 3)`: canonical body, lowest joint
    on the floor, first root at the xz origin, first frame facing +z."""
    pos = uniform_skeleton(joints_yup)
    pos[..., 1] -= pos[..., 1].min()
    pos -= pos[0, 0] * np.array([1.0, 0.0, 1.0])
    q0 = facing_quat(pos[:1])[0]
    return qrot(q0, pos)


def foot_contacts(pos: np.ndarray, threshold: float) -> np.ndarray:
    """Contacts `(T-1, 4)` of l_ankle, l_foot, r_ankle, r_foot: squared per-frame displacement
    below `threshold` (HumanML3D's rule)."""
    feet = list(FOOT_LEFT + FOOT_RIGHT)
    disp2 = np.sum((pos[1:, feet] - pos[:-1, feet]) ** 2, axis=-1)
    return (disp2 < threshold).astype(np.float64)


def root_channels(root: np.ndarray, r_rot: np.ndarray) -> np.ndarray:
    """Root positions `(T, 3)` (y-up) and headings `(T, 4)` (world -> facing) -> channels 0-3
    `(T-1, 4)`: angular velocity (half-angle difference), linear xz velocity in the facing
    frame, height. Trajectory control builds its fixed root from the same formulas."""
    dq = qmul(r_rot[1:], qinv(r_rot[:-1]))
    rot_vel = np.arcsin(np.clip(dq[:, 2], -1.0, 1.0))
    lin_vel = qrot(r_rot[1:], root[1:] - root[:-1])[:, [0, 2]]
    return np.concatenate([rot_vel[:, None], lin_vel, root[:-1, 1:2]], axis=-1)


def features_from_positions(pos: np.ndarray, contact_threshold: float) -> np.ndarray:
    """Canonical y-up positions `(T, 22, 3)` -> features `(T-1, 263)` float64."""
    r_rot = facing_quat(pos)  # world -> facing
    root = pos[:, 0]
    # ric: every joint relative to the root's floor projection, in the facing frame
    rel = pos - root[:, None] * np.array([1.0, 0.0, 1.0])
    ric = qrot(r_rot[:, None], rel)[:, 1:]
    rot6d = quat_to_cont6d(chain_rotations(pos, qinv(r_rot)))[:, 1:]
    local_vel = qrot(r_rot[:-1, None], pos[1:] - pos[:-1])
    n = len(pos) - 1
    return np.concatenate(
        [
            root_channels(root, r_rot),
            ric[:-1].reshape(n, -1),
            rot6d[:-1].reshape(n, -1),
            local_vel.reshape(n, -1),
            foot_contacts(pos, contact_threshold),
        ],
        axis=-1,
    )


def recover_root(features: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root heading `(..., T, 4)` (world -> facing) and position `(..., T, 3)` from features
    `(..., T, 263)` by integrating the root velocities (HumanML3D's recover_root_rot_pos)."""
    rot_vel = features[..., 0]
    angle = np.zeros_like(rot_vel)
    angle[..., 1:] = np.cumsum(rot_vel[..., :-1], axis=-1)
    quat = qyaw(2.0 * angle, axis=1)  # rot_vel holds half-angles
    step = np.zeros(rot_vel.shape + (3,))
    step[..., 1:, 0] = features[..., :-1, 1]
    step[..., 1:, 2] = features[..., :-1, 2]
    pos = np.cumsum(qrot(qinv(quat), step), axis=-2)
    pos[..., 1] = features[..., 3]
    return quat, pos


def recover_from_ric(features: np.ndarray) -> np.ndarray:
    """Joint positions `(..., T, 22, 3)` (y-up, canonical frame) from features `(..., T, 263)`."""
    features = np.asarray(features, dtype=np.float64)
    quat, root = recover_root(features)
    ric = features[..., 4:67].reshape(features.shape[:-1] + (NUM_JOINTS - 1, 3))
    joints = qrot(qinv(quat)[..., None, :], ric)
    joints[..., 0] += root[..., None, 0]
    joints[..., 2] += root[..., None, 2]
    return np.concatenate([root[..., None, :], joints], axis=-2)


class H3D263(Representation):
    """HumanML3D features. `fps` is the frame rate of the joints given to `encode` (HumanML3D
    uses 20); it only sets the foot-contact threshold."""

    name = "h3d263"
    dim = 263
    integrated_channels = (0, 1, 2)  # recover_root integrates the yaw and xz velocities

    def __init__(self, fps: float = 20.0, contact_threshold_20fps: float = 0.002) -> None:
        self.fps = float(fps)
        # displacement^2 per frame scales with 1/fps^2 for the same speed
        self.contact_threshold = contact_threshold_20fps * (20.0 / self.fps) ** 2
        self._owner = _channel_joint()

    @property
    def channel_joint(self) -> np.ndarray:
        return self._owner

    def _check(self, joints: np.ndarray) -> np.ndarray:
        joints = validate_joints(joints)
        if len(joints) < 2:
            raise ValueError(f"h3d263 needs at least 2 frames of joints, got {len(joints)}")
        return joints.astype(np.float64)

    def canonicalize(self, joints: np.ndarray) -> np.ndarray:
        pos = canonical_positions(zup_to_yup(self._check(joints)))
        return yup_to_zup(pos[:-1]).astype(np.float32)

    def encode(self, joints: np.ndarray) -> np.ndarray:
        pos = canonical_positions(zup_to_yup(self._check(joints)))
        return features_from_positions(pos, self.contact_threshold).astype(np.float32)

    def decode(self, features: np.ndarray) -> np.ndarray:
        features = np.asarray(features)
        if features.shape[-1] != self.dim:
            raise ValueError(f"h3d263 features must have {self.dim} channels, got shape "
                             f"{features.shape}")
        return yup_to_zup(recover_from_ric(features)).astype(np.float32)
