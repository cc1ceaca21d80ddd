"""Quaternion and 6-D rotation math on numpy arrays, vectorised over any leading shape.

Also the two yaw helpers every task shares: `wrap_angle` and `rotate_z`.

Quaternions are `(..., 4)` in (w, x, y, z) order, unit norm, acting on column vectors. Euler angle
conversions live in scipy (`scipy.spatial.transform.Rotation`); these are the few operations the
motion code needs in bulk, where scipy's flat API would force reshapes on every call.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def qnormalize(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def qinv(q: np.ndarray) -> np.ndarray:
    """Inverse of unit quaternions `(..., 4)` (the conjugate)."""
    return q * np.array([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)


def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product `a * b` (apply b, then a); shapes broadcast."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def qrot(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors `(..., 3)` by unit quaternions `(..., 4)`; shapes broadcast."""
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def qbetween(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Shortest-arc unit quaternions `(..., 4)` that rotate directions u onto v `(..., 3)`.

    Opposite vectors get a half turn about an axis perpendicular to u.
    """
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    u, v = np.broadcast_arrays(u, v)
    dot = np.sum(u * v, axis=-1, keepdims=True)
    q = np.concatenate([1.0 + dot, np.cross(u, v)], axis=-1)
    opposite = dot[..., 0] < -1.0 + 1e-9
    if np.any(opposite):
        uo = u[opposite]
        # any axis perpendicular to u: cross with the coordinate axis least aligned with it
        helper = np.eye(3)[np.argmin(np.abs(uo), axis=-1)]
        axis = np.cross(uo, helper)
        q[opposite] = np.concatenate([np.zeros((len(uo), 1)), axis], axis=-1)
    return qnormalize(q)


def qyaw(angle: np.ndarray, axis: int = 1) -> np.ndarray:
    """Quaternions `(..., 4)` rotating by `angle` (radians) about coordinate axis `axis`."""
    angle = np.asarray(angle, dtype=np.float64)
    q = np.zeros(angle.shape + (4,))
    q[..., 0] = np.cos(angle / 2)
    q[..., 1 + axis] = np.sin(angle / 2)
    return q


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternions `(..., 4)` wxyz -> rotation matrices `(..., 3, 3)`."""
    flat = q.reshape(-1, 4)
    mats = Rotation.from_quat(flat[:, [1, 2, 3, 0]]).as_matrix()
    return mats.reshape(q.shape[:-1] + (3, 3))


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """Rotation matrices `(..., 3, 3)` -> unit quaternions `(..., 4)` wxyz, w >= 0."""
    flat = Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat()[:, [3, 0, 1, 2]]
    flat *= np.where(flat[:, :1] < 0, -1.0, 1.0)
    return flat.reshape(m.shape[:-2] + (4,))


def quat_to_cont6d(q: np.ndarray) -> np.ndarray:
    """Quaternions `(..., 4)` -> the continuous 6-D representation `(..., 6)`: the first two
    columns of the rotation matrix, as HumanML3D stores them (column 0 then column 1)."""
    m = quat_to_matrix(q)
    return np.concatenate([m[..., :, 0], m[..., :, 1]], axis=-1)


def cont6d_to_matrix(d6: np.ndarray) -> np.ndarray:
    """6-D rotations `(..., 6)` -> rotation matrices `(..., 3, 3)` by Gram-Schmidt."""
    a, b = d6[..., :3], d6[..., 3:]
    x = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - np.sum(x * b, axis=-1, keepdims=True) * x
    y = b / np.linalg.norm(b, axis=-1, keepdims=True)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def frame_from_vectors(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """Orthonormal frames `(..., 3, 3)` whose columns are (e1, e2, e3): e2 along `primary`,
    e1 along the part of `secondary` perpendicular to it, e3 = e1 x e2.

    Used to give a joint with several children (pelvis, chest) a full orientation from two bones.
    """
    e2 = primary / np.linalg.norm(primary, axis=-1, keepdims=True)
    s = secondary - np.sum(secondary * e2, axis=-1, keepdims=True) * e2
    e1 = s / np.linalg.norm(s, axis=-1, keepdims=True)
    e3 = np.cross(e1, e2)
    return np.stack([e1, e2, e3], axis=-1)


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Angles (rad) wrapped into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def rotate_z(points: np.ndarray, yaw: float | np.ndarray) -> np.ndarray:
    """Points `(..., 3)` rotated by `yaw` radians about +z: one angle, or one per leading index
    (e.g. `(T,)` angles for `(T, J, 3)` points, frame by frame)."""
    yaw = np.asarray(yaw, dtype=np.float64)
    yaw = yaw.reshape(yaw.shape + (1,) * (np.ndim(points) - 1 - yaw.ndim))
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.array(points, dtype=np.float64, copy=True)
    out[..., 0] = c * points[..., 0] - s * points[..., 1]
    out[..., 1] = s * points[..., 0] + c * points[..., 1]
    return out
