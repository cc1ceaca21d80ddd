import json

import numpy as np
import pytest

from msq.motion import Motion, MotionError


def _walk(frames: int = 61, fps: float = 30.0) -> Motion:
    t = np.arange(frames) / fps
    rng = np.random.default_rng(3)
    base = rng.normal(scale=0.3, size=(22, 3)).astype(np.float32)
    joints = base[None] + np.stack([t * 1.2, np.sin(2 * np.pi * t), 0.9 + 0.02 * t], -1)[:, None]
    return Motion(joints=joints, fps=fps, text="a person walks forward", meta={"take": "x"})


def test_save_load_roundtrip_is_exact(tmp_path):
    m = _walk()
    path = m.save(tmp_path / "sub" / "walk.npz")
    back = Motion.load(path)
    assert np.array_equal(back.joints, m.joints)
    assert back.fps == m.fps and back.text == m.text and back.meta == m.meta
    with np.load(path, allow_pickle=False) as data:
        assert set(data.files) == {"joints", "fps", "text", "meta"}
        assert json.loads(str(data["meta"])) == {"take": "x"}
    assert not list(tmp_path.glob("sub/.*part")), "temporary file left behind"


def test_resample_interpolates_linearly():
    m = _walk(frames=121, fps=120.0)
    r = m.resample(30.0)
    assert r.fps == 30.0 and r.num_frames == 31
    assert np.allclose(r.joints, m.joints[::4], atol=1e-6)
    up = m.resample(240.0)
    # midpoints of a motion whose x is linear in time are exact
    assert up.num_frames == 241
    assert np.allclose(up.joints[1, :, 0], 0.5 * (m.joints[0, :, 0] + m.joints[1, :, 0]), atol=1e-6)
    odd = m.resample(50.0)  # non-integer ratio: frame k at k/50 s
    t = np.arange(odd.num_frames) / 50.0
    assert np.allclose(odd.joints[:, 0, 0] - odd.joints[0, 0, 0], 1.2 * t, atol=1e-5)
    assert abs(odd.duration - m.duration) < 1 / 50.0


@pytest.mark.parametrize(
    "joints, fps, message",
    [
        (np.zeros((10, 21, 3)), 30, "expected shape"),
        (np.zeros((0, 22, 3)), 30, "zero frames"),
        (np.full((5, 22, 3), np.nan), 30, "NaN or inf, first at frame 0"),
        (np.zeros((5, 22, 3)), 0, "positive number"),
        (np.zeros((5, 22, 3)), -3, "positive number"),
        (np.zeros((5, 22, 3)), float("inf"), "positive number"),
    ],
)
def test_validation_errors(joints, fps, message):
    with pytest.raises(MotionError, match=message):
        Motion(joints=joints, fps=fps)


def test_nan_frame_is_located():
    joints = np.zeros((9, 22, 3))
    joints[7, 3, 1] = np.inf
    with pytest.raises(MotionError, match="first at frame 7"):
        Motion(joints=joints, fps=20)


def test_load_rejects_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        Motion.load(tmp_path / "missing.npz")
    np.savez(tmp_path / "nofps.npz", joints=np.zeros((3, 22, 3)))
    with pytest.raises(MotionError, match="missing key"):
        Motion.load(tmp_path / "nofps.npz")
    np.savez(tmp_path / "obj.npz", joints=np.array([None, 1], dtype=object), fps=30.0)
    with pytest.raises(MotionError, match="nofps|obj.npz"):
        Motion.load(tmp_path / "obj.npz")
    (tmp_path / "text.npz").write_text("not a zip")
    with pytest.raises(MotionError, match=r"text\.npz: not an NPZ \(zip\) file"):
        Motion.load(tmp_path / "text.npz")
    (tmp_path / "empty.npz").write_bytes(b"")
    with pytest.raises(MotionError, match=r"empty\.npz: the file is empty \(0 bytes\)"):
        Motion.load(tmp_path / "empty.npz")
    # a bare joints array with its rate given by the caller
    assert Motion.load(tmp_path / "nofps.npz", fps=20.0).fps == 20.0


def test_slice_and_copy():
    m = _walk()
    s = m.slice(10, 20)
    assert s.num_frames == 10 and np.array_equal(s.joints, m.joints[10:20])
    with pytest.raises(MotionError, match="empty"):
        m.slice(70, 80)
