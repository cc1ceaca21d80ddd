"""msq.foot_cleanup on real CMU takes: two-bone IK is exact, a real walk made to skate is
pinned back (skating within 1.5x of the take's own, bones and everything above the hips kept),
a real walk is barely touched, a motion off the ground is left alone and says so."""

from __future__ import annotations

import numpy as np
import pytest

from msq.foot_cleanup import (
    FootCleanupConfig,
    clean_feet,
    clean_motion,
    cleanup_config,
    foot_contacts,
    tidy,
    two_bone_ik,
)
from msq.skeleton import bone_lengths

LEG_JOINTS = [4, 5, 7, 8, 10, 11]  # knees, ankles, toe bases: all the cleanup may move


@pytest.fixture(scope="module")
def walk(cmu_dir):
    from msq.io import load_bvh

    return load_bvh(cmu_dir / "131_01.bvh").resample(20).joints.astype(np.float64)


def slid(joints: np.ndarray, amplitude: float = 0.15, hz: float = 1.0) -> np.ndarray:
    """The whole body swayed sideways: the feet slide while planted, the poses are real."""
    out = joints.copy()
    t = np.arange(len(joints)) / 20.0
    out[..., 0] += amplitude * np.sin(2 * np.pi * hz * t)[:, None]
    return out


def test_two_bone_ik_reaches_and_keeps_lengths(walk):
    hip, knee, ankle = walk[:, 1], walk[:, 4], walk[:, 7]
    target = ankle + np.array([0.05, -0.03, 0.04])
    k2, a2, ok = two_bone_ik(hip, knee, ankle, target)
    assert ok.all()
    np.testing.assert_allclose(a2, target, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(k2 - hip, axis=-1),
                               np.linalg.norm(knee - hip, axis=-1), atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(a2 - k2, axis=-1),
                               np.linalg.norm(ankle - knee, axis=-1), atol=1e-9)
    # a 7 cm move of the ankle turns the thigh a little, never flips the knee
    u, v = knee - hip, k2 - hip
    cos = np.einsum("ij,ij->i", u, v) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).max() < 25.0
    far = hip + (ankle - hip) * 3.0                    # beyond reach: the leg straightens
    _, a3, ok3 = two_bone_ik(hip, knee, ankle, far)
    assert not ok3.any()
    reach = np.linalg.norm(knee - hip, axis=-1) + np.linalg.norm(ankle - knee, axis=-1)
    np.testing.assert_allclose(np.linalg.norm(a3 - hip, axis=-1), reach, atol=1e-4)


def test_tidy_closes_gaps_and_drops_blips():
    m = np.array([1, 1, 0, 1, 1, 0, 0, 0, 1, 0, 0, 1, 1], bool)
    assert tidy(m, gap=1, shortest=3).astype(int).tolist() == [1, 1, 1, 1, 1, 0, 0, 0, 0, 0,
                                                               0, 0, 0]
    assert tidy(m, gap=2, shortest=3).astype(int).tolist() == [1, 1, 1, 1, 1, 0, 0, 0, 1, 1,
                                                               1, 1, 1]


def test_a_sliding_real_walk_is_pinned_back(walk):
    bad = slid(walk)
    out, rep = clean_feet(bad, 20.0)
    assert rep.skating_before["ratio"] > 0.3                       # the slide skates
    # within 1.5x of real motion's skating ratio (0.031, the task table's held-out Real row)
    assert rep.skating_after["ratio"] <= 1.5 * 0.031
    own = clean_feet(walk, 20.0)[1].skating_before["speed"]       # the take's own, 0.155 m/s
    assert rep.skating_after["speed"] < 1.5 * own < 0.5 * rep.skating_before["speed"]
    still = [j for j in range(22) if j not in LEG_JOINTS]
    np.testing.assert_array_equal(out[:, still], bad[:, still])   # hips and above untouched
    np.testing.assert_allclose(bone_lengths(out), bone_lengths(bad), atol=1e-9)
    assert 1.0 < rep.mean_change_mm < 30.0 and sum(rep.contacts) > 0


def test_a_real_walk_is_barely_touched(walk):
    out, rep = clean_feet(walk, 20.0)
    assert rep.mean_change_mm < 5.0
    assert rep.skating_after["ratio"] <= rep.skating_before["ratio"]
    contact = foot_contacts(walk, 20.0)
    assert 0.2 < contact[:, [1, 3]].mean() < 0.8     # toes planted part of each stride


def test_support_heights_move_the_ground(walk):
    """The same walk on a 0.4 m platform, with the platform given as support, is cleaned the
    same way; without it the feet are 0.4 m above the floor and nothing is planted."""
    bad = slid(walk)
    up = bad + np.array([0.0, 0.0, 0.4])
    out, rep = clean_feet(up, 20.0, support=0.4)
    ref, _ = clean_feet(bad, 20.0)
    np.testing.assert_allclose(out - np.array([0.0, 0.0, 0.4]), ref, atol=1e-9)
    same, none = clean_feet(up, 20.0)
    assert sum(none.contact_frames) == 0 and "no ground contact" in none.note
    np.testing.assert_array_equal(same, up)


def test_clean_motion_reports_in_meta(walk):
    from msq.motion import Motion

    m = clean_motion(Motion(slid(walk).astype(np.float32), 20.0, text="a person walks"))
    rep = m.meta["foot_cleanup"]
    assert rep["skating_after"]["ratio"] < rep["skating_before"]["ratio"]
    assert m.joints.dtype == np.float32 and m.text == "a person walks"


def test_lock_root_removes_a_whole_body_slide(walk):
    bad = slid(walk)
    out, rep = clean_feet(bad, 20.0, config=FootCleanupConfig(lock_root=True))
    assert rep.root_shift_m > 0.05
    assert rep.skating_after["speed"] < 0.1 * rep.skating_before["speed"]


def test_bad_input_is_named():
    with pytest.raises(ValueError, match=r"must be \(T, 22, 3\)"):
        clean_feet(np.zeros((10, 21, 3)), 20.0)
    with pytest.raises(ValueError, match="NaN or inf"):
        clean_feet(np.full((10, 22, 3), np.nan), 20.0)
    with pytest.raises(ValueError, match="fps=0"):
        clean_feet(np.zeros((10, 22, 3)), 0)
    with pytest.raises(ValueError, match=r"support of shape \(3,\)"):
        clean_feet(np.zeros((10, 22, 3)), 20.0, support=np.zeros(3))
    with pytest.raises(ValueError, match="max_drift=0"):
        FootCleanupConfig(max_drift=0.0)
    assert cleanup_config(["blend_s=0.3"]).blend_s == 0.3
