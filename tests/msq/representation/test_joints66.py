"""joints66: global positions flattened joint-major; exact round trip, ownership, errors."""

from __future__ import annotations

import numpy as np
import pytest

from msq.axes import yup_to_zup
from msq.kinematics import forward_kinematics
from msq.motion import MotionError
from msq.representation import Joints66, get_representation
from msq.rotation import qmul, qyaw
from msq.skeleton import JOINT_INDEX, NUM_JOINTS, canonical_offsets


def walking_motion(num_frames: int = 90, fps: float = 30.0) -> np.ndarray:
    """A walk along a curve (z-up world, metres, float64), built by forward kinematics of the
    canonical body: swinging hips/knees/shoulders/elbows, a turning pelvis, bobbing root."""
    t = np.arange(num_frames) / fps
    phase = 2 * np.pi * 1.0 * t  # one stride per second
    local = np.zeros((num_frames, NUM_JOINTS, 4))
    local[..., 0] = 1.0
    # qyaw(angle, axis): rotation about a coordinate axis; axis 0 (x) swings limbs fore-aft
    heading = 0.4 * t  # slow turn, radians about y (up in the y-up rest frame)
    local[:, 0] = qmul(qyaw(heading, axis=1), qyaw(0.05 * np.sin(2 * phase), 0))
    swing = 0.5 * np.sin(phase)
    for name, sign in (("l_hip", 1.0), ("r_hip", -1.0)):
        local[:, JOINT_INDEX[name]] = qyaw(sign * swing, 0)
    for name, shift in (("l_knee", 0.0), ("r_knee", np.pi)):
        local[:, JOINT_INDEX[name]] = qyaw(0.6 * np.clip(np.sin(phase + shift), 0, None), 0)
    for name, sign in (("l_shoulder", -1.0), ("r_shoulder", 1.0)):
        local[:, JOINT_INDEX[name]] = qyaw(sign * 0.4 * np.sin(phase), 0)
    for name in ("l_elbow", "r_elbow"):
        local[:, JOINT_INDEX[name]] = qyaw(np.full(num_frames, -0.3), 0)
    speed = 1.2
    root = np.stack(
        [
            np.cumsum(speed * np.sin(heading)) / fps + 0.7,
            0.90 + 0.02 * np.cos(2 * phase),
            np.cumsum(speed * np.cos(heading)) / fps - 1.3,
        ],
        axis=-1,
    )
    joints_yup = forward_kinematics(local, root, canonical_offsets())
    return yup_to_zup(joints_yup)


@pytest.fixture(scope="module")
def rep() -> Joints66:
    return get_representation("joints66")


def test_registered(rep):
    assert isinstance(rep, Joints66)
    assert rep.name == "joints66"
    assert rep.dim == 66


def test_round_trip_is_exact(rep):
    joints = walking_motion()
    assert 0.0 < joints[:, :, 2].min() < 0.15  # ankles just above the floor: z-up
    feats = rep.encode(joints)
    assert feats.shape == (90, 66)
    assert feats.dtype == np.float32
    # channel 3j + k is joint j axis k: the scene frame is kept, no canonicalisation
    np.testing.assert_array_equal(feats[:, 3 * 7 + 2], joints[:, 7, 2].astype(np.float32))
    back = rep.decode(feats)
    assert back.shape == (90, 22, 3)
    assert back.dtype == np.float32
    np.testing.assert_array_equal(back, joints.astype(np.float32))
    np.testing.assert_array_equal(back, rep.canonicalize(joints))


def test_encode_and_canonicalize_copy(rep):
    joints = walking_motion(10).astype(np.float32)
    feats = rep.encode(joints)
    canon = rep.canonicalize(joints)
    feats[:] = 0.0
    canon[:] = 0.0
    assert np.abs(joints).sum() > 0  # the caller's array is untouched


def test_decode_batch(rep):
    batch = np.stack([rep.encode(walking_motion(20)), rep.encode(walking_motion(20) + 1.0)])
    out = rep.decode(batch.astype(np.float64))
    assert out.shape == (2, 20, 22, 3)
    assert out.dtype == np.float32
    np.testing.assert_array_equal(out[1], rep.decode(batch[1]))


def test_channel_joint(rep):
    owner = rep.channel_joint
    assert owner.shape == (66,)
    np.testing.assert_array_equal(owner, np.arange(66) // 3)
    np.testing.assert_array_equal(rep.channels([0]), [0, 1, 2])
    np.testing.assert_array_equal(rep.channels([21, 1]), [3, 4, 5, 63, 64, 65])
    with pytest.raises(ValueError):
        owner[0] = 5  # the shared table is read-only


@pytest.mark.parametrize(
    "bad",
    [np.zeros((10, 21, 3)), np.zeros((10, 66)), np.zeros((22, 3)), np.zeros((0, 22, 3))],
)
def test_encode_rejects_bad_shapes(rep, bad):
    with pytest.raises(MotionError, match="joints66.encode"):
        rep.encode(bad)


def test_encode_rejects_non_finite_and_non_numeric(rep):
    joints = walking_motion(5)
    joints[3, 4, 1] = np.nan
    with pytest.raises(MotionError, match="NaN"):
        rep.encode(joints)
    with pytest.raises(MotionError, match="numeric"):
        rep.encode(np.full((5, 22, 3), "x"))


@pytest.mark.parametrize("bad", [np.zeros((10, 65)), np.zeros(66), np.zeros((1, 2, 3, 66))])
def test_decode_rejects_bad_shapes(rep, bad):
    with pytest.raises(ValueError, match=r"\(T, 66\) or \(B, T, 66\)"):
        rep.decode(bad)


def test_canonicalize_rejects_bad_shapes(rep):
    with pytest.raises(MotionError):
        rep.canonicalize(np.zeros((4, 22, 2)))


def test_root_relative_form_is_exact_and_keeps_the_pose(rep):
    """The pelvis channels stay absolute, every other joint becomes its offset from the pelvis
    (so a translated walk has identical non-root channels), the inverse recovers the features
    to float rounding, and torch tensors take the same path with gradients."""
    import torch

    joints = walking_motion(90)
    feats = rep.encode(joints)
    rel = rep.to_root_relative(feats)
    assert rel.shape == feats.shape and rel is not feats
    np.testing.assert_array_equal(rel[:, :3], feats[:, :3])
    offsets = (joints[:, 1:] - joints[:, :1]).reshape(90, -1)
    np.testing.assert_allclose(rel[:, 3:], offsets, atol=1e-6)
    moved = rep.to_root_relative(rep.encode(joints + np.array([3.0, -2.0, 0.0])))
    np.testing.assert_allclose(moved[:, 3:], rel[:, 3:], atol=1e-5)
    assert np.abs(moved[:, :2] - rel[:, :2] - [3.0, -2.0]).max() < 1e-5
    np.testing.assert_allclose(rep.from_root_relative(rel), feats, atol=1e-6)
    np.testing.assert_array_equal(feats, rep.encode(joints))  # the input is not edited
    t = torch.from_numpy(feats[None]).requires_grad_(True)
    back = rep.from_root_relative(rep.to_root_relative(t))
    assert torch.allclose(back, t, atol=1e-6)
    back.sum().backward()
    assert torch.equal(t.grad, torch.ones_like(t))
    with pytest.raises(ValueError, match=r"expected features of shape \(\.\.\., 66\)"):
        rep.to_root_relative(np.zeros((4, 65)))
    assert get_representation("joints66").has_root_relative
    h3d = get_representation("h3d263")
    with pytest.raises(ValueError, match="'h3d263' has no root-relative form"):
        h3d.to_root_relative(np.zeros((4, 263)))
