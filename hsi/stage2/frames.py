"""The frame stage 2 works in: the motion's start frame.

h3d263 motions start at the origin facing +y on the floor, on the canonical body (HumanML3D's
retarget scales the root path by the leg-length ratio). Stage 2 sees the scene in that same
frame, so the tokens say where the body goes relative to the furniture:

    x_start = s * Rz(-yaw) (x_scene - [x0, y0, 0]) + [0, 0, lift]

Training: `motion_frame` fits (s, yaw, x0, y0, lift) to a motion so that its canonical form is
exactly the scene-frame motion mapped this way (s = `leg_scale`: a small person's room is
scaled up with them). Generation: `start_frame(xy, yaw)`, s = 1 (the output is the canonical
body), the floor at z = 0. All matrices are `(4, 4)` homogeneous, scene -> start frame.
"""

from __future__ import annotations

import numpy as np

from msq.representation.h3d263 import leg_scale, uniform_skeleton
from scenes.crop import apply_transform


class FrameFitError(ValueError):
    """A motion whose canonical form is not a rigid-and-scale image of it."""


def start_frame(xy: np.ndarray, yaw: float, scale: float = 1.0, lift: float = 0.0
                ) -> np.ndarray:
    """(4, 4) scene -> start frame for a body starting over `xy` `(2,)` facing `yaw`
    (radians about +z: the body faces Rz(yaw) +y, as in `hsi.generators.place_at`)."""
    c, s = np.cos(-yaw), np.sin(-yaw)
    m = np.eye(4)
    m[:3, :3] = scale * np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    m[:3, 3] = -m[:3, :3] @ np.array([xy[0], xy[1], 0.0]) + np.array([0.0, 0.0, lift])
    return m


def fit_yaw(a: np.ndarray, b: np.ndarray) -> float:
    """The rotation about +z (radians) taking centred xy points `a` `(N, 2)` closest to `b`."""
    cross = float((a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum())
    dot = float((a * b).sum())
    return float(np.arctan2(cross, dot))


def motion_frame(joints: np.ndarray, canonical: np.ndarray, tol: float = 5e-3) -> np.ndarray:
    """(4, 4) scene -> start frame of a motion: `joints` `(T, 22, 3)` in the scene and its
    canonical form `canonical` `(T', 22, 3)` (`representation.canonicalize(joints)`, T' <= T).
    The pelvis path of `canonical` must be the mapped one within `tol` metres."""
    j = np.asarray(joints, np.float64)
    can = np.asarray(canonical, np.float64)
    s = leg_scale(j)
    # the retargeted frame-0 body about its pelvis is an exact turn of the canonical one (the
    # retarget keeps bone directions and is equivariant under turns): it fixes the heading,
    # however little the pelvis moves
    body = uniform_skeleton(j[:1])[0]
    rot = fit_yaw(body[:, :2] - body[0, :2], can[0, :, :2] - can[0, 0, :2])
    m = start_frame(j[0, 0, :2], -rot, s)
    m[2, 3] = can[0, 0, 2] - s * j[0, 0, 2]
    got = apply_transform(m, j[:len(can), 0])
    err = float(np.abs(got - can[:, 0]).max())
    if err > tol:
        raise FrameFitError(f"the canonical pelvis path is {err:.4f} m from the scaled and turned "
                            f"scene path (tolerance {tol} m): not a start-frame image")
    return m
