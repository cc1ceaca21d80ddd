"""msq.render_compare: side-by-side original / reconstruction skeleton frames and MP4."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from msq.axes import yup_to_zup
from msq.render_compare import (
    HEADER_FRACTION,
    CompareStyle,
    compare_frames,
    per_frame_mpjpe,
    render_compare,
)
from msq.skeleton import JOINT_INDEX, NUM_JOINTS, PARENTS, canonical_offsets

SMALL = CompareStyle(width=320, height=200)


def walking_body(frames: int, fps: float = 20.0) -> np.ndarray:
    """The canonical rest pose gliding forward at 1 m/s: (T, 22, 3) z-up metres."""
    rest = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        rest[j] = rest[PARENTS[j]] + canonical_offsets()[j]
    joints = np.repeat(rest[None], frames, 0)
    joints[..., 2] += (np.arange(frames) / fps)[:, None]
    zup = yup_to_zup(joints)
    zup[..., 2] -= zup[..., 2].min()
    return zup.astype(np.float32)


def raised_arm(joints: np.ndarray) -> np.ndarray:
    """The same motion with the right forearm and hand lifted 40 cm."""
    out = joints.copy()
    for name in ("r_elbow", "r_wrist"):
        out[:, JOINT_INDEX[name], 2] += 0.4
    return out


def halves(frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Left and right panels of a frame, below the header band."""
    top = int(np.ceil(frame.shape[0] * HEADER_FRACTION))
    w = frame.shape[1] // 2
    return frame[top:, :w].astype(np.int16), frame[top:, w:].astype(np.int16)


def test_identical_motions_give_identical_halves() -> None:
    a = walking_body(3)
    frames = list(compare_frames(a, a.copy(), fps=20.0, style=SMALL))
    assert len(frames) == 3
    assert frames[0].shape == (200, 320, 3) and frames[0].dtype == np.uint8
    left, right = halves(frames[1])
    assert np.array_equal(left, right)
    assert left.min() < 100  # a skeleton was drawn (dark pixels on white)


def test_a_different_reconstruction_changes_the_right_half_only() -> None:
    a = walking_body(2)
    same = list(compare_frames(a, a, fps=20.0, style=SMALL))
    other = list(compare_frames(a, raised_arm(a), fps=20.0, style=SMALL))
    left, right = halves(other[0])
    assert np.abs(left - right).sum(-1).astype(bool).sum() > 50  # pixels that differ
    # the left panel (the original) is unchanged by what the reconstruction is
    assert np.array_equal(halves(same[0])[0], left)


def test_per_frame_mpjpe_is_the_known_offset() -> None:
    a = walking_body(4)
    b = a.copy()
    b[2] += np.array([0.0, 0.03, 0.04], np.float32)  # 5 cm on frame 2 only
    np.testing.assert_allclose(per_frame_mpjpe(a, b), [0, 0, 50, 0], atol=1e-3)


def test_mp4_has_every_frame_and_the_halves_follow_the_inputs(tmp_path: Path) -> None:
    a = walking_body(6)
    same = render_compare(a, a, tmp_path / "same.mp4", fps=20.0, style=SMALL)
    other = render_compare(a, raised_arm(a), tmp_path / "other.mp4", fps=20.0, style=SMALL)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["other.mp4", "same.mp4"]  # no .part
    v_same, v_other = iio.imread(same), iio.imread(other)
    assert v_same.shape == (6, 200, 320, 3) and v_other.shape == (6, 200, 320, 3)
    # pixels whose colour differs strongly between the halves: H.264 noise stays far below 60
    d_same = (np.abs(np.subtract(*halves(v_same[3]))).max(-1) > 60).sum()
    d_other = (np.abs(np.subtract(*halves(v_other[3]))).max(-1) > 60).sum()
    assert d_same < 5
    assert d_other > 50


def test_bad_input_is_named(tmp_path: Path) -> None:
    a = walking_body(3)
    with pytest.raises(ValueError, match="same number of frames"):
        list(compare_frames(a, a[:2], fps=20.0, style=SMALL))
    with pytest.raises(ValueError, match=r"expected an \.mp4"):
        render_compare(a, a, tmp_path / "x.gif", fps=20.0, style=SMALL)
    with pytest.raises(ValueError, match="even width"):
        list(compare_frames(a, a, fps=20.0, style=CompareStyle(width=321, height=200)))
    assert not list(tmp_path.iterdir())
