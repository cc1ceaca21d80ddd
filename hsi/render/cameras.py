"""Camera models for rendering motion in scenes: intrinsics, poses, projection and auto-framing.

Conventions (those of pyrender, which draws with them):
- A camera pose is a 4x4 camera-to-world matrix in OpenGL axes: the camera looks along its -z
  axis, +y is image up, +x is image right. The world is z-up metres (DESIGN.md).
- Pixels: u to the right from the left edge, v down from the top edge; pixel (i, j) covers
  u in [i, i+1), v in [j, j+1). A camera-frame point (x, y, z), z < 0, lands at
  u = cx + fx * x / -z, v = cy - fy * y / -z (pyrender's `IntrinsicsCamera`, same numbers).

Kinds (`make_camera`): "topdown" (HUMANISE-style, straight down on the whole scene and the
motion), "threequarter" (from above and to the side, fitted to the motion and the target),
"follow" (tracks the smoothed pelvis at a fixed distance) and "pose" (a user-given 4x4 or
eye/target/up). The fitted kinds solve for the camera distance in closed form so that every
framed point, grown by `pad` metres, lands inside the image with a margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KINDS = ("threequarter", "topdown", "follow", "pose")
BODY_PAD = 0.15  # m; the capsule proxy reaches this far beyond its joints (max radius 0.13)


class CameraError(ValueError):
    """An impossible camera: zero resolution or field of view, eye == target, a bad pose."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels for a `width` x `height` image."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if int(self.width) != self.width or int(self.height) != self.height or \
                self.width <= 0 or self.height <= 0:
            raise CameraError(f"resolution must be positive integers, got "
                              f"{self.width}x{self.height}")
        vals = np.array([self.fx, self.fy, self.cx, self.cy], float)
        if not np.isfinite(vals).all() or self.fx <= 0 or self.fy <= 0:
            raise CameraError(f"focal lengths must be finite and positive, got fx={self.fx}, "
                              f"fy={self.fy}")

    @classmethod
    def from_fov(cls, width: int, height: int, yfov_deg: float) -> Intrinsics:
        """Square pixels, principal point at the image centre, vertical field of view in
        degrees (0 < yfov < 180)."""
        if not 0.0 < float(yfov_deg) < 180.0:
            raise CameraError(f"vertical field of view must be in (0, 180) degrees, got "
                              f"{yfov_deg}")
        if width <= 0 or height <= 0:
            raise CameraError(f"resolution must be positive, got {width}x{height}")
        f = (height / 2.0) / np.tan(np.radians(yfov_deg) / 2.0)
        return cls(int(width), int(height), f, f, width / 2.0, height / 2.0)

    @property
    def matrix(self) -> np.ndarray:
        """`(3, 3)` K in the usual (u right, v down) form."""
        return np.array([[self.fx, 0, self.cx], [0, self.fy, self.cy], [0, 0, 1.0]])


@dataclass
class CameraTrack:
    """Intrinsics plus one pose per frame `(T, 4, 4)`, or a single pose `(1, 4, 4)` for a
    static camera (then every frame uses it and the renderer may take its fast path)."""

    intrinsics: Intrinsics
    poses: np.ndarray
    kind: str = "pose"

    def __post_init__(self) -> None:
        self.poses = np.asarray(self.poses, dtype=np.float64)
        if self.poses.ndim == 2:
            self.poses = self.poses[None]
        for p in self.poses:
            check_pose(p)

    @property
    def static(self) -> bool:
        return len(self.poses) == 1

    def pose(self, t: int) -> np.ndarray:
        """`(4, 4)` camera-to-world pose of frame `t`."""
        return self.poses[0 if self.static else t]

    def project(self, points: np.ndarray, t: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Pixels `(..., 2)` (u, v) and depth `(...,)` (metres in front of the camera; <= 0
        behind it) of world points `(..., 3)` seen from frame `t`'s pose."""
        return project(points, self.pose(t), self.intrinsics)


def project(points: np.ndarray, pose: np.ndarray, k: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Pixels `(..., 2)` and depth `(...,)` of world points `(..., 3)` for a camera-to-world
    `pose` (4, 4) (module docstring for the conventions)."""
    pts = np.asarray(points, dtype=np.float64)
    world_to_cam = np.linalg.inv(pose)
    cam = pts @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
    depth = -cam[..., 2]
    safe = np.where(np.abs(depth) > 1e-12, depth, 1e-12)
    u = k.cx + k.fx * cam[..., 0] / safe
    v = k.cy - k.fy * cam[..., 1] / safe
    return np.stack([u, v], axis=-1), depth


def check_pose(pose: np.ndarray) -> np.ndarray:
    """`pose` as a float `(4, 4)` rigid camera-to-world matrix, or `CameraError`."""
    p = np.asarray(pose, dtype=np.float64)
    if p.shape != (4, 4):
        if p.size == 16:
            p = p.reshape(4, 4)
        else:
            raise CameraError(f"a camera pose is a 4x4 matrix (16 numbers), got shape {p.shape}")
    if not np.isfinite(p).all():
        raise CameraError("camera pose contains NaN or inf")
    r = p[:3, :3]
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-4) or np.linalg.det(r) < 0 or \
            not np.allclose(p[3], [0, 0, 0, 1]):
        raise CameraError("camera pose must be rigid: an orthonormal right-handed rotation and "
                          "a last row of (0, 0, 0, 1)")
    return p


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = (0, 0, 1),
            target_key: str = "target") -> np.ndarray:
    """`(4, 4)` camera-to-world pose at `eye` (3,) looking at `target` (3,), image up towards
    `up` (3,). `target_key`: what messages call the target (the render config's `look_at`)."""
    eye, target, up = (np.asarray(v, dtype=np.float64).reshape(-1) for v in (eye, target, up))
    for name, v in (("eye", eye), (target_key, target), ("up", up)):
        if v.shape != (3,) or not np.isfinite(v).all():
            raise CameraError(f"camera {name} must be 3 finite numbers, got {v}")
    forward = target - eye
    dist = np.linalg.norm(forward)
    if dist < 1e-9:
        raise CameraError(f"camera eye and {target_key} coincide at {eye}: no view direction")
    forward /= dist
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9 * max(np.linalg.norm(up), 1e-12):
        raise CameraError(f"camera up {up} is parallel to the view direction {forward} (or zero)")
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, true_up, -forward, eye
    return pose


Margin = float | tuple[float, float, float, float]


def fit_distance(points: np.ndarray, centre: np.ndarray, pose_axes: np.ndarray, k: Intrinsics,
                 margin: Margin = 0.05, pad: float = 0.0, min_depth: float = 0.3) -> float:
    """Smallest distance d from `centre` (3,) back along the view direction such that every
    point `(N, 3)`, grown by `pad` metres sideways, lands inside the image `margin` from its
    edges (a fraction of width / height, or (left, right, top, bottom) fractions), and at least
    `min_depth` in front of the camera.

    `pose_axes` is the `(3, 3)` rotation of the camera (columns right, up, backward). A point at
    offset (a, b, e) from the centre along right, up, forward has depth z = d + e and u =
    cx + fx a / z, so each edge gives a linear lower bound on d: exact, no search."""
    left, right_m, top, bottom = (margin,) * 4 if np.isscalar(margin) else margin
    if not all(0.0 <= m < 1.0 for m in (left, right_m, top, bottom)):
        raise CameraError(f"margins must be fractions of the image in [0, 1), got {margin}")
    right, up, forward = pose_axes[:, 0], pose_axes[:, 1], -pose_axes[:, 2]
    off = np.asarray(points, dtype=np.float64).reshape(-1, 3) - centre
    a, b, e = off @ right, off @ up, off @ forward
    room = {"right": k.width * (1 - right_m) - k.cx, "left": k.cx - left * k.width,
            "top": k.cy - top * k.height, "bottom": k.height * (1 - bottom) - k.cy}
    if min(room.values()) <= 0:
        raise CameraError(f"the principal point ({k.cx}, {k.cy}) leaves no room inside the "
                          f"margins {margin}")
    need = np.maximum.reduce([  # the depth each point needs, edge by edge
        k.fx * np.maximum(a + pad, 0) / room["right"],
        k.fx * np.maximum(pad - a, 0) / room["left"],
        k.fy * np.maximum(b + pad, 0) / room["top"],
        k.fy * np.maximum(pad - b, 0) / room["bottom"],
        np.full_like(a, min_depth + pad),
    ])
    return float(np.max(need - e))


def _direction(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Unit vector from the focus towards the camera: azimuth about z from +x, elevation above
    the horizontal."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    return np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def facing_azimuth(joints: np.ndarray) -> float:
    """Mean facing direction (degrees about z from +x) of joints `(T, 22, 3)`: (l_hip - r_hip)
    x up, the direction the pelvis faces (a body with its right hand towards +x faces +y)."""
    hips = joints[:, 1] - joints[:, 2]
    face = np.cross(hips, [0.0, 0.0, 1.0]).sum(0)
    if np.linalg.norm(face[:2]) < 1e-9:
        return 90.0
    return float(np.degrees(np.arctan2(face[1], face[0])))


def fitted_view(points: np.ndarray, k: Intrinsics, azimuth_deg: float, elevation_deg: float,
                margin: Margin = 0.05, pad: float = BODY_PAD) -> np.ndarray:
    """`(4, 4)` pose looking at the centre of the points' bounding box `(N, 3)` from the given
    direction, as close as `fit_distance` allows."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    centre = (pts.min(0) + pts.max(0)) / 2
    back = _direction(azimuth_deg, elevation_deg)
    up = (0.0, 1.0, 0.0) if abs(back[2]) > 1 - 1e-9 else (0.0, 0.0, 1.0)
    axes = look_at(centre + back, centre, up)[:3, :3]
    d = fit_distance(pts, centre, axes, k, margin, pad)
    return look_at(centre + d * back, centre, up)


def threequarter(joints: np.ndarray, k: Intrinsics, extra: np.ndarray | None = None,
                 azimuth_deg: float | None = None, elevation_deg: float = 35.0,
                 margin: Margin = 0.05) -> np.ndarray:
    """Static pose framing every joint of every frame `(T, 22, 3)` and the `extra` points
    `(M, 3)` (the target's box corners); `azimuth_deg=None` puts the camera 35 degrees off the
    body's mean facing direction, so it sees the front three-quarters."""
    if not 0.0 < elevation_deg < 90.0:
        raise CameraError(f"three-quarter elevation must be in (0, 90) degrees, got "
                          f"{elevation_deg}")
    az = facing_azimuth(joints) + 35.0 if azimuth_deg is None else azimuth_deg
    pts = joints.reshape(-1, 3) if extra is None else np.concatenate(
        [joints.reshape(-1, 3), np.asarray(extra).reshape(-1, 3)])
    return fitted_view(pts, k, az, elevation_deg, margin)


def topdown(joints: np.ndarray, k: Intrinsics, scene_bounds: np.ndarray | None = None,
            margin: Margin = 0.05) -> np.ndarray:
    """Static pose straight down (image up = +y), framing the scene's floor rectangle from
    `scene_bounds` (2, 3) (HUMANISE-style whole-room view) and every joint `(T, 22, 3)`."""
    pts = joints.reshape(-1, 3)
    if scene_bounds is not None:
        (x0, y0, _), (x1, y1, _) = np.asarray(scene_bounds)
        floor = np.array([[x0, y0, 0], [x0, y1, 0], [x1, y0, 0], [x1, y1, 0]], float)
        pts = np.concatenate([pts, floor])
    return fitted_view(pts, k, 90.0, 90.0, margin)


def smooth(x: np.ndarray, sigma_frames: float) -> np.ndarray:
    """Gaussian smoothing `(T, D)` over time (edges padded by repetition); sigma 0: a copy."""
    x = np.asarray(x, dtype=np.float64)
    if sigma_frames <= 0 or len(x) < 2:
        return x.copy()
    r = int(np.ceil(3 * sigma_frames))
    w = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_frames) ** 2)
    w /= w.sum()
    padded = np.concatenate([np.repeat(x[:1], r, 0), x, np.repeat(x[-1:], r, 0)])
    return np.stack([np.convolve(padded[:, d], w, mode="valid") for d in range(x.shape[1])], 1)


def follow(joints: np.ndarray, k: Intrinsics, fps: float, smoothing_s: float = 0.5,
           azimuth_deg: float | None = None, elevation_deg: float = 25.0,
           margin: Margin = 0.05) -> np.ndarray:
    """Per-frame poses `(T, 4, 4)` looking at the Gaussian-smoothed (sigma `smoothing_s`
    seconds) pelvis from a fixed direction; one distance for the whole take, the largest any
    frame needs, so the body stays in frame and the zoom does not pump."""
    if not -90.0 < elevation_deg < 90.0:
        raise CameraError(f"follow elevation must be in (-90, 90) degrees, got {elevation_deg}")
    if smoothing_s < 0:
        raise CameraError(f"follow smoothing must be >= 0 seconds, got {smoothing_s}")
    az = facing_azimuth(joints) + 35.0 if azimuth_deg is None else azimuth_deg
    back = _direction(az, elevation_deg)
    centres = smooth(joints[:, 0], smoothing_s * fps)
    axes = look_at(back, np.zeros(3))[:3, :3]  # same rotation for every frame
    d = max(fit_distance(j, c, axes, k, margin, BODY_PAD) for j, c in zip(joints, centres,
                                                                           strict=True))
    return np.stack([look_at(c + d * back, c) for c in centres])


def make_camera(kind: str, joints: np.ndarray, k: Intrinsics, *, fps: float = 30.0,
                scene_bounds: np.ndarray | None = None, extra: np.ndarray | None = None,
                azimuth_deg: float | None = None, elevation_deg: float | None = None,
                margin: Margin = 0.05, smoothing_s: float = 0.5,
                pose: np.ndarray | None = None, eye: np.ndarray | None = None,
                target: np.ndarray | None = None, up: np.ndarray = (0, 0, 1)) -> CameraTrack:
    """A `CameraTrack` of `kind` (one of `KINDS`) for joints `(T, 22 * B, 3)`: B bodies side by
    side on axis 1, the first one leads (its facing sets the default azimuth, its pelvis is
    followed). "pose" takes `pose` (4, 4) or `eye`/`target`/`up`."""
    joints = np.asarray(joints, dtype=np.float64)
    if kind == "threequarter":
        el = 35.0 if elevation_deg is None else elevation_deg
        return CameraTrack(k, threequarter(joints, k, extra, azimuth_deg, el, margin), kind)
    if kind == "topdown":
        return CameraTrack(k, topdown(joints, k, scene_bounds, margin), kind)
    if kind == "follow":
        el = 25.0 if elevation_deg is None else elevation_deg
        return CameraTrack(k, follow(joints, k, fps, smoothing_s, azimuth_deg, el, margin), kind)
    if kind == "pose":
        if pose is not None:
            return CameraTrack(k, check_pose(pose), kind)
        if eye is None or target is None:
            raise CameraError("camera=pose needs pose= (16 numbers, camera-to-world) or both "
                              "eye=[x,y,z] and look_at=[x,y,z]")
        return CameraTrack(k, look_at(eye, target, up, target_key="look_at"), kind)
    raise CameraError(f"unknown camera kind {kind!r}; one of {', '.join(KINDS)}")
