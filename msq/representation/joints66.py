"""`joints66`: global joint positions in the scene frame, flattened (DESIGN.md "Representations").

This is the representation stage 2 uses in scenes: the features are the joints themselves (metres,
z-up world frame, nothing canonicalised away), so a generated motion stays where the scene put it.
Channel `3 * j + k` is joint `j`, axis `k` (joint-major), so every channel belongs to exactly one
joint and the pelvis's three channels are the root trajectory.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from msq.motion import validate_joints
from msq.representation.base import Representation
from msq.skeleton import NUM_JOINTS

_DIM = NUM_JOINTS * 3

# joint-major layout: channels 3j, 3j+1, 3j+2 belong to joint j; read-only so callers cannot
# corrupt the shared table through the property
_CHANNEL_JOINT = np.repeat(np.arange(NUM_JOINTS, dtype=np.int64), 3)
_CHANNEL_JOINT.flags.writeable = False


def _shift_by_root(features: Any, sign: float) -> Any:
    """A copy of `features (..., 66)` with `sign` x the pelvis added to joints 1..21; plain
    slicing, so numpy arrays and torch tensors (with autograd) both work."""
    if features.shape[-1] != _DIM:
        raise ValueError(f"joints66: expected features of shape (..., {_DIM}), got "
                         f"{tuple(features.shape)}")
    out = features * 1.0  # a new array/tensor of the caller's kind, never a view
    root = features[..., 0:3]
    for j in range(1, NUM_JOINTS):
        out[..., 3 * j: 3 * j + 3] += sign * root
    return out


class Joints66(Representation):
    """Global joint positions flattened to `(T, 66)` float32; encode/decode are exact inverses."""

    name = "joints66"
    dim = _DIM
    has_root_relative = True

    @property
    def channel_joint(self) -> np.ndarray:
        """`(66,)` int64, read-only: `channel_joint[3 * j + k] == j`."""
        return _CHANNEL_JOINT

    def encode(self, joints: np.ndarray) -> np.ndarray:
        """Joints `(T, 22, 3)` (metres, z-up) -> features `(T, 66)` float32, a new array.

        Raises `msq.motion.MotionError` (a ValueError) for a wrong shape, non-numeric data, zero
        frames or non-finite values.
        """
        arr = validate_joints(joints, where="joints66.encode")
        # copy so that editing the features never edits the caller's joints
        return arr.reshape(arr.shape[0], _DIM).copy()

    def decode(self, features: np.ndarray) -> np.ndarray:
        """Features `(T, 66)` -> joints `(T, 22, 3)`, or a batch `(B, T, 66)` -> `(B, T, 22, 3)`;
        float32, a new array.

        Non-finite values are passed through (a model's output is the caller's to judge); shape and
        dtype errors raise ValueError.
        """
        arr = np.asarray(features)
        if arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
            raise ValueError(f"joints66.decode: expected a numeric array, got dtype {arr.dtype}")
        if arr.ndim not in (2, 3) or arr.shape[-1] != _DIM:
            raise ValueError(
                f"joints66.decode: expected features of shape (T, {_DIM}) or (B, T, {_DIM}), "
                f"got {arr.shape}"
            )
        return arr.astype(np.float32).reshape(*arr.shape[:-1], NUM_JOINTS, 3)

    def to_root_relative(self, features: Any) -> Any:
        """Features `(..., 66)` (numpy array or torch tensor) -> a new array of the same shape:
        the pelvis channels unchanged, every other joint minus the pelvis (world axes, no
        rotation), so each channel keeps its owner joint and body-part channel sets still hold.
        Why: normalised over a scene set, absolute positions spread over metres and the pose
        is a small part of every channel; about the pelvis the joints spread over centimetres
        to decimetres."""
        return _shift_by_root(features, -1.0)

    def from_root_relative(self, features: Any) -> Any:
        """The inverse of `to_root_relative` (exact up to float rounding)."""
        return _shift_by_root(features, 1.0)

    def canonicalize(self, joints: np.ndarray) -> np.ndarray:
        """The identity: joints66 keeps the scene frame, so `decode(encode(j))` is `j` itself.
        Returns a validated float32 copy `(T, 22, 3)`."""
        return validate_joints(joints, where="joints66.canonicalize").copy()
