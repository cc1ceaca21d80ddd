"""Lying down on the floor and getting up: the quality bar holds, the body lies flat on the
floor and comes back to the stand it left, feet planted, and the caption names the floor."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsi.synth.floor import SEAT_CLEARANCE, plan_floor
from hsi.synth.language import describe_motion
from hsi.synth.lie import BACK_CLEARANCE
from hsi.synth.parametric_body import BodyShape
from hsi.synth.quality import check_motion, knee_flexion
from hsi.synth.segments import Segment, trunk_tilt
from hsi.synth.sequence import MotionSequence

SEEDS = range(8)


def _seq(seed: int) -> MotionSequence:
    rng = np.random.default_rng(seed)
    seq = MotionSequence(BodyShape.sample(rng), rng, start_yaw=float(rng.uniform(-3, 3)))
    return seq.hold(0.3).lie_down(None, hold_s=1.0).get_up().hold(0.3)


def test_lying_on_the_floor_and_getting_up_pass_the_quality_bar():
    for seed in SEEDS:
        seq = _seq(seed)
        m = seq.motion()
        report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
        assert report.failures == [], (seed, report.failures)
        assert knee_flexion(m.joints).max() < 150.0
        lie, up = seq.segments[1], seq.segments[2]
        assert (lie["action"], up["action"]) == ("lie", "get up")
        assert lie["surface"] == up["surface"] == "floor"
        j = m.joints.astype(np.float64)
        # lying: flat (trunk near horizontal), the back on the floor, the legs straight along it
        held = j[lie["stop"] - 10:lie["stop"]]
        assert trunk_tilt(held).min() > 80.0
        assert held[:, [3, 6, 9, 12], 2].min() == pytest.approx(BACK_CLEARANCE, abs=0.005)
        assert held[:, 0, 2].max() < 0.2
        assert knee_flexion(held).max() < 25.0
        # back to the stand it left: feet where they were, pelvis at the same height
        np.testing.assert_allclose(j[-1, [7, 8, 10, 11]], j[0, [7, 8, 10, 11]], atol=1e-4)
        assert j[-1, 0, 2] == pytest.approx(j[0, 0, 2], abs=0.01)


def test_the_plan_sits_behind_the_feet_and_lies_further_back():
    rng = np.random.default_rng(2)
    shape = BodyShape.sample(rng)
    seq = MotionSequence(shape, rng, start_yaw=0.7)
    plan = plan_floor(shape, seq.last, rng)
    fwd = np.array([-math.sin(0.7), math.cos(0.7)])
    centre = seq.last.ankles[0, :, :2].mean(0)
    assert 0.33 <= -(plan.seat[:2] - centre) @ fwd <= 0.42
    assert -(plan.lie[:2] - centre) @ fwd == pytest.approx(-(plan.seat[:2] - centre) @ fwd + 0.05)
    assert plan.squat[2] > plan.seat[2] > plan.lie[2] > 0.0
    # the legs lie straight out in front, heels down
    assert np.all((plan.ankles[:, :2] - plan.lie[:2]) @ fwd > 0.6)
    assert np.allclose(plan.ankles[:, 2], shape.ankle_height - 0.01)
    assert SEAT_CLEARANCE < plan.seat[2] < 0.3


def test_the_caption_says_the_floor():
    seq = _seq(4)
    m = seq.motion()
    segs = [Segment("stand", 0, seq.segments[1]["start"]),
            Segment("lie", seq.segments[1]["start"], seq.segments[2]["start"],
                    hold=(seq.segments[2]["start"] - 20, seq.segments[2]["start"])),
            Segment("stand", seq.segments[2]["start"], m.num_frames)]
    assert describe_motion(m, segs) == "a person lies down on the floor and gets up."


def test_getting_up_needs_the_body_lying():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="get_up needs the body lying"):
        MotionSequence(BodyShape.sample(rng), rng).get_up()
