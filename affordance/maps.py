"""Ground-truth affordance maps: how close selected body joints come to each scene point.

For points P `(N, 3)` and a motion's joints `(T, 22, 3)` in the same frame, channel c of the
map is exp(-d_c^2 / (2 sigma^2)) with d_c(p) = min over frames of |p - joint_c(t)|, for the six
joints of `JOINTS` (pelvis, left foot, right foot, neck, left wrist, right wrist) and sigma
0.8 m (afford-motion's HUMANISE setting). A point the pelvis passes through scores 1; one 0.8 m
from every pelvis position scores 0.61, 2 m away 0.04. Models are trained on the map normalised
per channel (`MapStats`, whose mean and std travel with the checkpoint).

The nearest distances come from a k-d tree over each joint's trajectory (scipy), so a map costs
about N log T per channel, not N x T.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

JOINTS: tuple[int, ...] = (0, 10, 11, 12, 20, 21)
JOINT_NAMES: tuple[str, ...] = ("pelvis", "left_foot", "right_foot", "neck", "left_wrist",
                                "right_wrist")
SIGMA = 0.8


class MapError(ValueError):
    """Inputs a map cannot be made from (shapes, non-finite values)."""


def _check(points: np.ndarray, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    p = np.asarray(points, np.float64)
    j = np.asarray(joints, np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or not len(p):
        raise MapError(f"points: expected a non-empty (N, 3) array, got shape {p.shape}")
    if j.ndim != 3 or j.shape[1:] != (22, 3) or not len(j):
        raise MapError(f"joints: expected (T, 22, 3) in SMPL order, got shape {j.shape}")
    for name, a in (("points", p), ("joints", j)):
        if not np.isfinite(a).all():
            raise MapError(f"{name}: contain NaN or inf")
    return p, j


def joint_distances(points: np.ndarray, joints: np.ndarray,
                    joint_ids: tuple[int, ...] = JOINTS) -> np.ndarray:
    """`(N, len(joint_ids))` float32: per point, the smallest distance (m) to each joint over
    all frames of `joints` `(T, 22, 3)`."""
    p, j = _check(points, joints)
    out = np.empty((len(p), len(joint_ids)), np.float32)
    for c, k in enumerate(joint_ids):
        out[:, c] = cKDTree(j[:, k]).query(p, k=1)[0]
    return out


def affordance_map(points: np.ndarray, joints: np.ndarray, sigma: float = SIGMA,
                   joint_ids: tuple[int, ...] = JOINTS) -> np.ndarray:
    """`(N, 6)` float32 in (0, 1]: exp(-d^2 / (2 sigma^2)) of `joint_distances`."""
    if not sigma > 0:
        raise MapError(f"sigma={sigma}: expected a positive length in metres")
    d = joint_distances(points, joints, joint_ids)
    return np.exp(-(d.astype(np.float64) ** 2) / (2 * sigma * sigma)).astype(np.float32)


@dataclass(frozen=True)
class MapStats:
    """Per-channel mean and std of maps `(6,)`, for normalising model targets."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def of(cls, maps: np.ndarray, floor: float = 1e-3) -> MapStats:
        """Statistics of maps `(..., 6)` (every point of every map counts once)."""
        flat = np.asarray(maps, np.float64).reshape(-1, np.shape(maps)[-1])
        return cls(flat.mean(0).astype(np.float32),
                   np.maximum(flat.std(0), floor).astype(np.float32))

    def normalise(self, maps: np.ndarray) -> np.ndarray:
        return ((np.asarray(maps, np.float32) - self.mean) / self.std).astype(np.float32)

    def denormalise(self, normed: np.ndarray) -> np.ndarray:
        return (np.asarray(normed, np.float32) * self.std + self.mean).astype(np.float32)

    def to_dict(self) -> dict[str, list[float]]:
        return {"mean": [float(v) for v in self.mean], "std": [float(v) for v in self.std]}

    @classmethod
    def from_dict(cls, data: dict) -> MapStats:
        mean, std = np.asarray(data["mean"], np.float32), np.asarray(data["std"], np.float32)
        if mean.shape != (len(JOINTS),) or std.shape != mean.shape or not (std > 0).all():
            raise MapError(f"map statistics: expected {len(JOINTS)} means and positive stds, "
                           f"got {data}")
        return cls(mean, std)
