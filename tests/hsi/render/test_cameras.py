"""Camera models (hsi.render.cameras): projection conventions, auto-framing that keeps every joint
in the image, smoothing of the follow camera, and clear errors for impossible cameras. No GL
here."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.render.cameras import (
    CameraError,
    CameraTrack,
    Intrinsics,
    check_pose,
    facing_azimuth,
    fit_distance,
    look_at,
    make_camera,
    project,
    smooth,
)
from hsi.scoring.body_proxy import tpose_joints

K = Intrinsics.from_fov(160, 120, 45.0)


def walk(frames: int = 40) -> np.ndarray:
    """A T-pose gliding from (-1.5, -1) to (1.5, 1) with a bob: joints (T, 22, 3)."""
    t = np.linspace(0, 1, frames)[:, None, None]
    path = np.array([-1.5, -1.0, 0.0]) + t * np.array([3.0, 2.0, 0.0])
    bob = np.zeros_like(path)
    bob[..., 2] = 0.05 * np.sin(12 * t[..., 0])
    return tpose_joints()[None] + path + bob


def test_intrinsics_from_fov() -> None:
    assert K.fx == pytest.approx(60 / np.tan(np.radians(22.5)))
    assert (K.cx, K.cy) == (80.0, 60.0)
    assert np.allclose(K.matrix, [[K.fx, 0, 80], [0, K.fy, 60], [0, 0, 1]])


def test_project_conventions() -> None:
    pose = look_at([0, -5, 0], [0, 0, 0], up=[0, 0, 1])  # looking along +y, z up
    uv, depth = project(np.array([[0, 0, 0], [1, 0, 0], [0, 0, 1], [0, -6, 0]]), pose, K)
    assert np.allclose(uv[0], [80, 60]) and depth[0] == pytest.approx(5)
    assert uv[1, 0] > 80 and uv[1, 1] == pytest.approx(60)      # +x is image right
    assert uv[2, 1] < 60 and uv[2, 0] == pytest.approx(80)      # +z (world up) is image up
    assert uv[1, 0] - 80 == pytest.approx(K.fx / 5)
    assert depth[3] < 0                                          # behind the camera


@pytest.mark.parametrize("kind", ["threequarter", "topdown", "follow"])
def test_auto_cameras_keep_every_joint_in_frame(kind: str) -> None:
    joints = walk()
    margin = 0.05
    bounds = np.array([[-3, -2.5, 0], [3, 2.5, 2.7]])
    track = make_camera(kind, joints, K, fps=30, scene_bounds=bounds, margin=margin)
    assert track.static == (kind != "follow")
    for t in range(len(joints)):
        uv, depth = track.project(joints[t], t)
        assert (depth > 0.3).all()
        assert (uv[:, 0] >= margin * K.width).all() and (uv[:, 0] <= (1 - margin) * K.width).all()
        assert (uv[:, 1] >= margin * K.height).all()
        assert (uv[:, 1] <= (1 - margin) * K.height).all()


def test_threequarter_is_tight_and_frames_the_target() -> None:
    """With no pad, some framed point touches the margin (the distance is the smallest that
    fits), and the target's corners are framed too."""
    joints = walk()
    target = np.array([[2.5, 2.0, 0.0], [3.0, 2.5, 0.8]])
    corners = np.array([[x, y, z] for x in target[:, 0] for y in target[:, 1]
                        for z in target[:, 2]])
    pose = make_camera("threequarter", joints, K, extra=corners, margin=0.1).pose(0)
    pts = np.concatenate([joints.reshape(-1, 3), corners])
    uv, _ = project(pts, pose, K)
    assert (uv >= [16 - 1e-6, 12 - 1e-6]).all() and (uv <= [144 + 1e-6, 108 + 1e-6]).all()
    # tight: refit without the body pad and some point sits on the margin
    centre = (pts.min(0) + pts.max(0)) / 2
    d = fit_distance(pts, centre, pose[:3, :3], K, margin=0.1, pad=0.0)
    back = pose[:3, 2]
    tight = look_at(centre + d * back, centre)
    uv, _ = project(pts, tight, K)
    gaps = np.concatenate([uv[:, 0] - 16, 144 - uv[:, 0], uv[:, 1] - 12, 108 - uv[:, 1]])
    assert gaps.min() == pytest.approx(0, abs=1e-6)


def test_threequarter_faces_the_body() -> None:
    joints = walk(5)  # the T-pose faces +y
    assert facing_azimuth(joints) == pytest.approx(90)
    eye = make_camera("threequarter", joints, K).pose(0)[:3, 3]
    centre = joints.reshape(-1, 3).mean(0)
    assert eye[1] > centre[1] and eye[2] > centre[2]  # in front of it, above it


def test_topdown_looks_straight_down() -> None:
    pose = make_camera("topdown", walk(), K).pose(0)
    assert np.allclose(pose[:3, 2], [0, 0, 1])  # camera backward axis = world up
    assert np.allclose(pose[:3, 1], [0, 1, 0])  # image up = +y


def test_follow_is_smooth_and_centred() -> None:
    rng = np.random.default_rng(0)
    joints = walk(60) + rng.normal(0, 0.03, (60, 1, 3))  # jittery pelvis
    track = make_camera("follow", joints, K, fps=30, smoothing_s=0.3)
    eyes = track.poses[:, :3, 3]
    jitter_eye = np.abs(np.diff(eyes, 2, axis=0)).mean()
    jitter_body = np.abs(np.diff(joints[:, 0], 2, axis=0)).mean()
    assert jitter_eye < 0.2 * jitter_body
    uv, _ = track.project(joints[30, 0], 30)
    assert np.linalg.norm(uv - [80, 60]) < 20  # the pelvis stays near the image centre
    assert np.allclose(smooth(np.ones((10, 3)), 2.0), 1.0)


def test_user_pose_and_eye_target() -> None:
    pose = look_at([3, -3, 2], [0, 0, 1])
    track = make_camera("pose", walk(3), K, pose=pose.ravel().tolist())
    assert np.allclose(track.pose(2), pose) and track.static
    track = make_camera("pose", walk(3), K, eye=[3, -3, 2], target=[0, 0, 1])
    assert np.allclose(track.pose(0), pose)


@pytest.mark.parametrize("make, match", [
    (lambda: look_at([1, 2, 3], [1, 2, 3]), "coincide"),
    (lambda: look_at([0, 0, 5], [0, 0, 0], up=[0, 0, 1]), "parallel"),
    (lambda: Intrinsics.from_fov(160, 120, 0.0), "field of view"),
    (lambda: Intrinsics.from_fov(160, 120, 180.0), "field of view"),
    (lambda: Intrinsics.from_fov(0, 120, 45.0), "resolution"),
    (lambda: Intrinsics(160, 120, -1.0, 1.0, 80, 60), "focal"),
    (lambda: check_pose(np.diag([2.0, 1, 1, 1])), "rigid"),
    (lambda: check_pose(np.full((4, 4), np.nan)), "NaN"),
    (lambda: check_pose(np.eye(3)), "4x4"),
    (lambda: make_camera("fisheye", walk(3), K), "unknown camera"),
    (lambda: make_camera("pose", walk(3), K), r"needs pose= .* or both eye=\[x,y,z\] and "
                                               r"look_at=\[x,y,z\]"),
    (lambda: make_camera("threequarter", walk(3), K, elevation_deg=90), "elevation"),
    (lambda: CameraTrack(K, np.zeros((4, 4))), "rigid"),
])
def test_impossible_cameras(make, match: str) -> None:
    with pytest.raises(CameraError, match=match):
        make()
