"""Arm gestures on a standing body: the feet never move, the arms do what the record says and
stay within the quality bounds, and the captions measured on them say the same."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.action_words import CLAP_M, PUNCH_REACH, action_clause, number_word, times_word
from hsi.synth.gestures import GESTURES, gesture_tracks
from hsi.synth.parametric_body import BodyShape
from hsi.synth.quality import check_motion
from hsi.synth.sequence import MotionSequence

SEEDS = range(6)


def _gesture(kind: str, seed: int, hand: str | None = None):
    rng = np.random.default_rng(seed)
    seq = MotionSequence(BodyShape.sample(rng), rng, start_yaw=float(rng.uniform(-3, 3)))
    seq.gesture(kind, hand)
    return seq.motion(), seq.segments[-1]


def _runs(mask: np.ndarray) -> int:
    return int(np.count_nonzero(np.diff(np.r_[0, mask.astype(int)]) == 1))


@pytest.mark.parametrize("kind", GESTURES)
def test_gestures_keep_the_feet_and_the_quality_bounds(kind):
    for seed in SEEDS:
        m, _ = _gesture(kind, seed)
        feet = m.joints[:, [7, 8, 10, 11]]
        assert np.abs(feet - feet[:1]).max() < 1e-5  # planted exactly
        report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
        assert report.failures == [], (kind, seed, report.failures)


@pytest.mark.parametrize("hand", ["left", "right"])
def test_a_wave_raises_the_named_hand_above_its_shoulder_and_swings_it(hand):
    m, rec = _gesture("wave", 1, hand)
    s = 0 if hand == "left" else 1
    lift = m.joints[:, 20 + s, 2] - m.joints[:, 16 + s, 2]
    other = m.joints[:, 21 - s, 2] - m.joints[:, 17 - s, 2]
    assert lift.max() > 0.25 and other.max() < 0.0
    # the swing: the wrist's sideways speed changes sign about twice per cycle
    side = np.gradient(m.joints[:, 20 + s, :2], axis=0)
    up = lift > 0.15
    turns = np.count_nonzero(np.diff(np.sign(side[up] @ side[up][len(side[up]) // 2])) != 0)
    assert abs(turns - 2 * rec["cycles"]) <= 2
    assert action_clause("wave", m.joints, m.fps) == f"waves the {hand} hand"


def test_claps_are_counted_as_drawn():
    for seed in SEEDS:
        m, rec = _gesture("clap", seed)
        gap = np.linalg.norm(m.joints[:, 20] - m.joints[:, 21], axis=-1)
        assert _runs(gap < CLAP_M) == rec["claps"]
        assert gap.min() < 0.08  # the palms meet (wrist joints 5 cm apart)
        assert action_clause("clap", m.joints, m.fps) == f"claps {times_word(rec['claps'])}"


def test_punches_reach_out_and_are_counted_as_drawn():
    for seed in SEEDS:
        m, rec = _gesture("punch", seed)
        words = action_clause("punch", m.joints, m.fps)
        if rec["hand"] == "both":
            assert words == f"throws {number_word(rec['punches'])} punches"
        else:
            assert words == f"punches {times_word(rec['punches'])} with the {rec['hand']} fist"
    m, rec = _gesture("punch", 0, "right")
    j = m.joints.astype(float)
    arm = np.linalg.norm(j[0, 19] - j[0, 17]) + np.linalg.norm(j[0, 21] - j[0, 19])
    assert np.linalg.norm(j[:, 21] - j[:, 17], axis=-1).max() > PUNCH_REACH * arm


def test_raise_and_point_are_worded_from_the_pose():
    m, _ = _gesture("raise", 2, "both")
    assert (m.joints[:, [20, 21], 2].min(axis=1) > m.joints[:, 15, 2]).sum() > 10
    assert action_clause("raise", m.joints, m.fps) == "raises both arms above the head"
    m, _ = _gesture("raise", 2, "left")
    assert action_clause("raise", m.joints, m.fps) == "reaches up with the left hand"
    for seed in SEEDS:
        m, rec = _gesture("point", seed)
        way = "forward" if rec["direction"] == "forward" else f"to the {rec['hand']}"
        want = f"points {way} with the {rec['hand']} hand"
        assert action_clause("point", m.joints, m.fps) == want


def test_bad_gesture_arguments_are_refused():
    rng = np.random.default_rng(0)
    seq = MotionSequence(BodyShape.sample(rng), rng)
    with pytest.raises(ValueError, match="unknown gesture 'dance'"):
        gesture_tracks("dance", seq.shape, seq.last, rng)
    with pytest.raises(ValueError, match="hand must be one of"):
        gesture_tracks("wave", seq.shape, seq.last, rng, hand="middle")
    seq.state = "seated"  # a seated body cannot gesture: the state is checked first
    with pytest.raises(ValueError, match="gesture needs the body standing"):
        seq.gesture("wave")
