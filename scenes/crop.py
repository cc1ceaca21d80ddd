"""afford-motion's scene crop: a square in xy around a trajectory (or a target), recentred.

A crop is the stage-1 input: `num_points` scene points from a `size` x `size` m square in xy
(all heights kept), moved into the crop frame where the square's xy centre is the origin and
z = 0 lies at the 2nd height percentile of the returned points (a floor estimate that ignores
the few points below the floor that scans have). Every crop returns the 4x4 matrix that maps the
scene frame to the crop frame, so whatever is predicted in the crop (joints, contact points) maps
back with `apply_transform(invert(matrix), xyz)`.

Resampling to exactly `num_points`: with more points in the square, a seeded random subset
without replacement; with fewer, every point once plus a seeded random draw with replacement for
the rest (so nothing is lost and repeats are spread at random). The returned order is the sorted
index order of the chosen points, so equal seeds give equal crops.

afford-motion normalises with the points' own xy bounding-box centre and the 5th height
percentile; this project uses the square's centre and the 2nd percentile, which makes the
centre independent of where the scan happens to have points.
"""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np

from scenes.points import ScenePoints, sample_points

if TYPE_CHECKING:
    from scenes.scene import Scene

FLOOR_PERCENTILE = 2.0


class CropWarning(UserWarning):
    """The trajectory does not fit in the crop square; the crop is centred on it and the
    trajectory's ends lie outside."""


class CropError(ValueError):
    """A crop that cannot be made (bad arguments, or no scene points inside the square)."""


# -- rigid transform helpers ------------------------------------------------------------------
def translation(offset: np.ndarray) -> np.ndarray:
    """The 4x4 matrix that adds `offset` (3,)."""
    matrix = np.eye(4)
    matrix[:3, 3] = np.asarray(offset, dtype=np.float64)
    return matrix


def apply_transform(matrix: np.ndarray, xyz: np.ndarray) -> np.ndarray:
    """Points `(..., 3)` (e.g. joints `(T, 22, 3)`) moved by the 4x4 `matrix`; float inputs keep
    their dtype (computed in float64)."""
    xyz = np.asarray(xyz)
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.shape != (4, 4):
        raise ValueError(f"expected a 4x4 matrix, got shape {matrix.shape}")
    if xyz.shape[-1:] != (3,):
        raise ValueError(f"expected points of shape (..., 3), got {xyz.shape}")
    out = xyz.astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
    return out.astype(xyz.dtype) if np.issubdtype(xyz.dtype, np.floating) else out


def invert(matrix: np.ndarray) -> np.ndarray:
    """Inverse of a 4x4 transform; rigid ones (orthonormal rotation) are inverted in closed form
    (R^T, -R^T t), so a pure translation inverts exactly."""
    matrix = np.asarray(matrix, dtype=np.float64)
    rot, shift = matrix[:3, :3], matrix[:3, 3]
    rigid = np.allclose(rot @ rot.T, np.eye(3), atol=1e-9) and np.allclose(matrix[3], [0, 0, 0, 1])
    if not rigid:
        return np.linalg.inv(matrix)
    out = np.eye(4)
    out[:3, :3] = rot.T
    out[:3, 3] = -rot.T @ shift
    return out


# -- crops ------------------------------------------------------------------------------------
def _trajectory_xy(trajectory: np.ndarray) -> np.ndarray:
    traj = np.asarray(trajectory, dtype=np.float64)
    if traj.ndim == 1:
        traj = traj[None]
    if traj.ndim != 2 or traj.shape[1] not in (2, 3) or len(traj) == 0:
        raise CropError(f"trajectory must be (T, 2) or (T, 3) with T >= 1, got {traj.shape}")
    if not np.isfinite(traj).all():
        raise CropError("trajectory has non-finite values")
    return traj[:, :2]


def crop_centre(trajectory: np.ndarray, size: float = 4.0, *, random_offset: bool = False,
                seed: int = 0) -> np.ndarray:
    """The xy centre `(2,)` of a `size` m square containing the trajectory's xy bounding box.

    Default: the box's centre. With `random_offset`, a seeded uniform draw among all centres
    whose square still contains the box (afford-motion's training-time jitter). A box larger
    than the square (on either axis) gives its centre and a `CropWarning`."""
    xy = _trajectory_xy(trajectory)
    lo, hi = xy.min(0), xy.max(0)
    extent = hi - lo
    if (extent > size).any():
        warnings.warn(
            f"the trajectory's xy box ({extent[0]:.2f} x {extent[1]:.2f} m) is larger than the "
            f"{size:g} m crop; the crop is centred on it and parts of the trajectory lie outside",
            CropWarning, stacklevel=3)
        return (lo + hi) / 2
    if not random_offset:
        return (lo + hi) / 2
    # centres c with c - size/2 <= lo and hi <= c + size/2
    rng = np.random.default_rng(seed)
    return rng.uniform(hi - size / 2, lo + size / 2)


def _resample_index(count: int, num_points: int, rng: np.random.Generator) -> np.ndarray:
    """`num_points` indices into `count` items: a subset when there are enough, otherwise all
    of them plus a draw with replacement (see the module docstring)."""
    if count >= num_points:
        return np.sort(rng.choice(count, num_points, replace=False))
    extra = rng.choice(count, num_points - count, replace=True)
    return np.sort(np.concatenate([np.arange(count), extra]))


def crop_around(points: ScenePoints, centre_xy: np.ndarray, size: float = 4.0,
                num_points: int = 8192, seed: int = 0) -> tuple[ScenePoints, np.ndarray]:
    """The `size` x `size` m crop centred at `centre_xy` (2,), e.g. a target object's centre
    when only the goal is known.

    Returns `(crop, matrix)`: `crop` has exactly `num_points` points in the crop frame (xy centre
    0, z = 0 at the 2nd height percentile of the returned points), `matrix` (4, 4) maps the scene
    frame to the crop frame. Raises `CropError` when no point lies in the square."""
    if size <= 0 or num_points <= 0:
        raise CropError(f"size and num_points must be positive, got {size}, {num_points}")
    centre = np.asarray(centre_xy, dtype=np.float64).reshape(-1)[:2]
    if centre.shape != (2,) or not np.isfinite(centre).all():
        raise CropError(f"centre_xy must be two finite numbers, got {centre_xy!r}")
    xy = np.asarray(points.xyz[:, :2], dtype=np.float64)
    inside = np.flatnonzero(np.all(np.abs(xy - centre) <= size / 2, axis=1))
    if len(inside) == 0:
        raise CropError(f"no scene points in the {size:g} m square centred at "
                        f"({centre[0]:.2f}, {centre[1]:.2f})")
    rng = np.random.default_rng(seed)
    chosen = points.select(inside[_resample_index(len(inside), num_points, rng)])
    floor = np.percentile(chosen.xyz[:, 2].astype(np.float64), FLOOR_PERCENTILE)
    matrix = translation([-centre[0], -centre[1], -floor])
    return chosen.transformed(matrix), matrix


def crop_points(points: ScenePoints, trajectory: np.ndarray, size: float = 4.0,
                num_points: int = 8192, seed: int = 0, *,
                random_offset: bool = False) -> tuple[ScenePoints, np.ndarray]:
    """afford-motion's crop: the `size` m square in xy that contains the xy bounding box of
    `trajectory` `(T, 2)` or `(T, 3)` (scene frame), centred on that box (or jittered with
    `random_offset`, see `crop_centre`); a box larger than the square warns (`CropWarning`).

    Returns `(crop, matrix)` as `crop_around` does; map the trajectory into the crop frame with
    `apply_transform(matrix, xyz)` and results back with `apply_transform(invert(matrix), xyz)`."""
    centre = crop_centre(trajectory, size, random_offset=random_offset, seed=seed)
    return crop_around(points, centre, size, num_points, seed)


def crop_scene(scene: Scene, trajectory: np.ndarray | None = None, *,
               centre_xy: np.ndarray | None = None, size: float = 4.0, num_points: int = 8192,
               seed: int = 0, oversample: float = 1.25) -> tuple[ScenePoints, np.ndarray]:
    """Sample `scene` densely enough that the square holds about `oversample` x `num_points`
    points (at most 64 x `num_points` in all), then crop it (around `trajectory`, or at
    `centre_xy`), so a small crop of a large scene is not made of repeats."""
    if (trajectory is None) == (centre_xy is None):
        raise CropError("pass exactly one of trajectory or centre_xy")
    centre = (crop_centre(trajectory, size, seed=seed) if trajectory is not None
              else np.asarray(centre_xy, dtype=np.float64)[:2])
    half = size / 2
    centroids = np.asarray(scene.mesh.triangles_center)[:, :2]
    areas = np.asarray(scene.mesh.area_faces)
    inside = np.all(np.abs(centroids - centre) <= half, axis=1)
    # first guess from the area of faces centred in the square; big faces make it rough, so
    # one correction from the count a first sample actually put inside
    fraction = float(areas[inside].sum() / areas.sum()) if inside.any() else 1.0
    wanted, cap = num_points * oversample, 64 * num_points
    total = min(int(np.ceil(wanted / fraction)), cap)
    points = sample_points(scene, total, seed=seed)
    count = int(np.all(np.abs(points.xyz[:, :2] - centre) <= half, axis=1).sum())
    if count < num_points and total < cap:
        total = min(int(np.ceil(total * wanted / max(count, 1))), cap)
        points = sample_points(scene, total, seed=seed)
    return crop_around(points, centre, size, num_points, seed)
