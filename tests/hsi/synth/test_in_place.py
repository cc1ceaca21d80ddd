"""Crouches and jumps from a stand: the pelvis goes where the record says, planted feet do not
slide, jumps leave the floor as often and travel as far as drawn, and the words agree."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.action_words import FLOOR_REACH_M, action_clause, times_word
from hsi.synth.in_place import crouch_tracks, jump_tracks
from hsi.synth.parametric_body import BodyShape
from hsi.synth.quality import MAX_ACCELERATION, check_motion
from hsi.synth.sequence import MotionSequence

SEEDS = range(6)


def _seq(seed: int) -> MotionSequence:
    rng = np.random.default_rng(seed)
    return MotionSequence(BodyShape.sample(rng), rng, start_yaw=float(rng.uniform(-3, 3)))


@pytest.mark.parametrize("kind", ["squat", "pick up"])
def test_crouches_drop_the_pelvis_as_drawn_with_the_feet_planted(kind):
    for seed in SEEDS:
        seq = _seq(seed).crouch(kind)
        m, rec = seq.motion(), seq.segments[-1]
        z = m.joints[:, 0, 2]
        # the record's drop is the asked one; the pelvis path goes down and back as much
        assert z[0] - z.min() == pytest.approx(rec["drop_m"], abs=0.02)
        assert abs(z[-1] - z[0]) < 0.01
        feet = m.joints[:, [7, 8, 10, 11]]
        assert np.abs(feet - feet[:1]).max() < 1e-5
        report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
        assert report.failures == [], (kind, seed, report.failures)
        floor = float(feet[..., 2].min())
        low = float(m.joints[:, [20, 21], 2].min()) - floor
        assert (low < FLOOR_REACH_M) == (kind == "pick up")
        words = action_clause(kind, m.joints, m.fps)
        assert words.startswith("bends down" if kind == "pick up" else "squats down")


@pytest.mark.parametrize("forward", [False, True])
def test_jumps_leave_the_floor_as_often_and_go_as_far_as_drawn(forward):
    for seed in SEEDS:
        seq = _seq(seed).jump(forward=forward)
        m, rec = seq.motion(), seq.segments[-1]
        feet = m.joints[:, [7, 8, 10, 11], 2]
        up = feet.min(axis=1) > feet[0].min() + 0.05
        flights = int(np.count_nonzero(np.diff(np.r_[0, up.astype(int)]) == 1))
        assert flights == rec["jumps"]
        moved = m.joints[-1, [7, 8], :2].mean(0) - m.joints[0, [7, 8], :2].mean(0)
        assert np.linalg.norm(moved) == pytest.approx(rec["distance_m"], abs=0.02)
        assert np.abs(feet[-1] - feet[0]).max() < 1e-4  # standing on the floor again
        report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
        assert report.acceleration_max <= MAX_ACCELERATION
        assert report.sliding_max < 0.03
        words = action_clause("jump", m.joints, m.fps)
        n = rec["jumps"]
        if forward:
            assert words == ("jumps forward" if n == 1 else f"jumps forward {times_word(n)}")
        else:
            assert words == f"jumps {times_word(n)} on the spot"


def test_a_jump_flies_for_the_ballistic_time():
    seq = _seq(3).jump(forward=False, jumps=1)
    m, rec = seq.motion(), seq.segments[-1]
    pelvis = m.joints[:, 0, 2].astype(float)
    k = int(np.argmax(pelvis))
    # the apex is v0^2 / 2g above take-off: with flight time T, g T^2 / 8
    t = rec["flight_s"][0]
    takeoff = pelvis[0] + 0.04  # the heels rose 0.04-0.06 m before take-off
    assert pelvis[k] - takeoff == pytest.approx(9.81 * t * t / 8, abs=0.03)


def test_bad_in_place_arguments_are_refused():
    seq = _seq(0)
    with pytest.raises(ValueError, match="kind must be one of"):
        crouch_tracks(seq.shape, seq.last, seq.rng, kind="kneel")
    with pytest.raises(ValueError, match="jumps must be >= 1"):
        jump_tracks(seq.shape, seq.last, seq.rng, jumps=0)
