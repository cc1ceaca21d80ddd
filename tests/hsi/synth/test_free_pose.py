"""Free poses: random arm, trunk and knee poses on a standing body within the quality bounds,
the feet planted exactly, back to the frame they started from, and captioned from the joints."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.action_words import action_clause
from hsi.synth.free_pose import free_pose_tracks
from hsi.synth.parametric_body import BodyShape
from hsi.synth.quality import check_motion, elbow_flexion
from hsi.synth.sequence import MotionSequence


def _free(seed: int, keys: int | None = None):
    rng = np.random.default_rng(seed)
    seq = MotionSequence(BodyShape.sample(rng), rng, start_yaw=float(rng.uniform(-3, 3)))
    seq.hold(0.5).free_pose(keys).hold(0.5)
    return seq.motion(), seq.segments[-2]


def test_free_poses_keep_the_feet_and_the_quality_bounds():
    for seed in range(10):
        m, seg = _free(seed)
        assert seg["action"] == "free pose" and 2 <= seg["keys"] <= 6
        feet = m.joints[:, [7, 8, 10, 11]]
        assert np.abs(feet - feet[:1]).max() < 1e-5  # planted exactly
        report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
        assert report.failures == [], (seed, report.failures)
        a, b = seg["start"], seg["stop"]
        # it ends where it began: the standing pose, every joint
        np.testing.assert_allclose(m.joints[b - 1], m.joints[a], atol=2e-3)


def test_the_poses_cover_the_arm_space():
    """Over 10 seeds the wrists go from below the hips to above the head, in front and out to
    the side, and the elbows bend from nearly straight to well bent (what no gesture alone
    does: each holds one pose family)."""
    up, fwd, side, bend = [], [], [], []
    for seed in range(10):
        m, seg = _free(seed)
        j = m.joints[seg["start"]:seg["stop"]].astype(np.float64)
        rel = j[:, 20] - j[:, 16]  # left wrist about the left shoulder
        f = j[0, 2] - j[0, 1]  # hip axis (left -> right): forward is up x it
        fwd_dir = np.cross([0.0, 0.0, 1.0], f / np.linalg.norm(f))
        up.append(rel[:, 2])
        fwd.append(rel @ fwd_dir)
        side.append(rel @ (-f / np.linalg.norm(f)))
        bend.append(elbow_flexion(j)[:, 0])
    up, fwd, side, bend = (np.concatenate(x) for x in (up, fwd, side, bend))
    assert up.min() < -0.4 and up.max() > 0.35
    assert fwd.max() > 0.35 and side.max() > 0.35
    assert bend.min() < 25.0 and bend.max() > 90.0


def test_the_caption_names_the_arms():
    m, seg = _free(3)
    j = m.joints[seg["start"]:seg["stop"]]
    assert action_clause("free pose", j, m.fps) == "moves both arms around"
    still = j.copy()
    still[:, [18, 20]] = j[:1, [18, 20]] + (j[:, [16]] - j[:1, [16]])  # the left arm held
    assert action_clause("free pose", still, m.fps) == "moves the right arm around"


def test_bad_keys_are_refused():
    rng = np.random.default_rng(0)
    seq = MotionSequence(BodyShape.sample(rng), rng)
    with pytest.raises(ValueError, match="keys=0; expected 1-20 key poses"):
        free_pose_tracks(seq.shape, seq.last, rng, 30.0, keys=0)
