"""Travelling beyond straight ahead: arc and circle paths, walking backwards, side steps and
turns on the spot, measured on the assembled joints and worded by the captions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsi.synth.action_words import action_clause
from hsi.synth.language import describe_motion
from hsi.synth.parametric_body import BodyShape
from hsi.synth.quality import check_motion
from hsi.synth.segments import Segment, heading_turn
from hsi.synth.sequence import MotionSequence
from hsi.synth.stepping import arc_path, circle_path
from msq.eval.prompt_measures import measure


def _seq(seed: int, yaw: float = 0.4) -> MotionSequence:
    rng = np.random.default_rng(seed)
    return MotionSequence(BodyShape.sample(rng), rng, start_yaw=yaw)


def test_arc_path_starts_tangent_and_turns_by_the_angle():
    path = arc_path((1.0, 2.0), 0.0, 1.5, 90.0)  # heading 0 faces +y; a left turn
    assert np.allclose(path[0], (1.0, 2.0))
    centre = np.array([1.0 - 1.5, 2.0])
    assert np.allclose(np.linalg.norm(path - centre, axis=1), 1.5)
    assert np.allclose(path[-1], centre + (0.0, 1.5), atol=1e-9)  # a quarter to the left
    right = arc_path((0.0, 0.0), 0.0, 1.0, -180.0)
    assert np.allclose(right[-1], (2.0, 0.0), atol=1e-9)
    assert np.allclose(circle_path((0, 0), 0.0, 1.0)[-1], (0.0, 0.0), atol=1e-9)
    with pytest.raises(ValueError, match="radius must be > 0"):
        arc_path((0, 0), 0.0, 0.0, 90.0)


@pytest.mark.parametrize("clockwise", [False, True])
def test_a_circle_walk_turns_a_full_turn_and_is_captioned_so(clockwise):
    seq = _seq(1)
    start = seq.last.ankles[0].mean(0)[:2]
    seq.walk_path(circle_path(start, float(seq.last.pelvis_yaw[0]), 0.9, clockwise), 0.9)
    m = seq.motion()
    turn = heading_turn(m.joints.astype(float))
    assert abs(turn) > 300 and (turn < 0) == clockwise
    facts = measure(m.joints, m.fps)
    assert facts["path_m"] > 4.5 and facts["displacement_m"] < 0.5
    way = "clockwise" if clockwise else "counterclockwise"
    walk = [s for s in seq.segments if s["action"] == "walk"][0]
    seg = [Segment("walk", walk["start"], walk["stop"])]
    assert f"in a circle {way}" in describe_motion(m, seg)


def test_walking_backwards_faces_away_from_the_travel_without_sliding():
    seq = _seq(2)
    here = seq.last.ankles[0].mean(0)[:2]
    yaw = float(seq.last.pelvis_yaw[0])
    behind = here - 2.0 * np.array([-math.sin(yaw), math.cos(yaw)])
    seq.walk_path(np.stack([here, behind]), speed=0.7, backward=True)
    m = seq.motion()
    facts = measure(m.joints, m.fps)
    assert facts["forward_m"] < -1.8 and facts["net_turn_deg"] < 15
    report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
    assert report.sliding_max < 0.03 and report.failures == []
    walk = [s for s in seq.segments if s["action"] == "walk"][0]
    assert walk["backward"] is True
    seg = [Segment("walk", walk["start"], walk["stop"])]
    assert describe_motion(m, seg).endswith("backward.")


@pytest.mark.parametrize("to_left", [True, False])
def test_side_steps_move_across_the_facing_by_steps_times_step(to_left):
    seq = _seq(3).sidestep(to_left, 4, 0.2)
    m = seq.motion()
    facts = measure(m.joints, m.fps)
    assert facts["sideways_m"] == pytest.approx(0.8, abs=0.03)
    assert abs(facts["forward_m"]) < 0.05 and facts["net_turn_deg"] < 5
    report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
    assert report.sliding_max < 1e-3 and report.failures == []
    side = "left" if to_left else "right"
    assert action_clause("sidestep", m.joints, m.fps) == f"steps sideways to the {side}"


@pytest.mark.parametrize("degrees", [-180.0, 120.0, 90.0])
def test_a_turn_on_the_spot_turns_by_the_angle(degrees):
    seq = _seq(4).turn(degrees)
    m = seq.motion()
    assert heading_turn(m.joints.astype(float)) == pytest.approx(degrees, abs=6.0)
    assert measure(m.joints, m.fps)["displacement_m"] < 0.1
    words = action_clause("turn", m.joints, m.fps)
    assert words == ("turns around in place" if abs(degrees) > 135 else
                     f"turns {'left' if degrees > 0 else 'right'} in place")
    with pytest.raises(ValueError, match="turns 20-200 degrees"):
        seq.turn(300.0)
