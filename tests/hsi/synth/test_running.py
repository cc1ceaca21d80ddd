"""Runs from a stand to a stand: the quality bar holds, the pace and the flights are those drawn
(and of the order of the real jog 02_03), feet stay planted, and the words follow the pace."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.action_words import FAST_MPS, JOG_MPS, action_clause
from hsi.synth.parametric_body import BodyShape
from hsi.synth.quality import SLIDING_MAX, check_motion
from hsi.synth.running import RunStyle, plan_footfalls, run_tracks
from hsi.synth.sequence import MotionSequence
from msq.eval.prompt_measures import AIRBORNE_M, measure
from msq.skeleton import FEET

SEEDS = range(8)


def _seq(seed: int) -> MotionSequence:
    rng = np.random.default_rng(seed)
    return MotionSequence(BodyShape.sample(rng), rng, start_yaw=float(rng.uniform(-3, 3)))


def _airborne(j: np.ndarray) -> np.ndarray:
    """`(T,)` every foot joint `AIRBORNE_M` above the floor, per frame (the rule whose count is
    `msq.eval.prompt_measures`' airborne_frames)."""
    z = j[:, list(FEET), 2]
    return (z - np.percentile(z.min(1), 2) > AIRBORNE_M).all(1)


def _steady(seq: MotionSequence) -> tuple[np.ndarray, dict]:
    seg = seq.segments[-1]
    a, b = seg["steady"]
    return seq.motion().joints[seg["start"] + a:seg["start"] + b].astype(np.float64), seg


def test_runs_pass_the_quality_bar_and_hold_the_drawn_pace():
    for seed in SEEDS:
        seq = _seq(seed).hold(0.3).run()
        m = seq.motion()
        report = check_motion(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
        assert report.failures == [], (seed, report.failures)
        assert report.sliding_max < SLIDING_MAX and report.num_stances >= 8
        steady, seg = _steady(seq)
        assert len(steady) >= 0.6 * m.fps  # at least 0.6 s at the pace
        pace = np.linalg.norm(steady[-1, 0, :2] - steady[0, 0, :2]) / (len(steady) - 1) * m.fps
        assert pace == pytest.approx(seg["speed"], rel=0.05)
        # every steady step has a flight; both feet down together only near the ends
        air = _airborne(steady)
        assert air.sum() == measure(steady, m.fps)["airborne_frames"]
        assert 0.2 < air.mean() < 0.45, (seed, air.mean())
        flights = int(np.sum(np.diff(air.astype(int)) == 1))
        steps = seg["cadence"] * len(steady) / m.fps
        assert flights >= steps - 2
        # the pelvis bobs once per step: 3-15 cm (02_03: 12.9 cm)
        z = steady[:, 0, 2]
        assert 0.03 < z.max() - z.min() < 0.15
        # it ends standing where it stopped: feet together, nothing moving
        end = m.joints[-5:].astype(np.float64)
        assert np.abs(np.diff(end, axis=0)).max() < 0.005
        travelled = np.linalg.norm(m.joints[-1, 0, :2] - m.joints[0, 0, :2])
        assert travelled == pytest.approx(seg["distance"], abs=0.1)


def test_footfalls_alternate_and_flights_open_between_steady_steps():
    rng = np.random.default_rng(3)
    shape = BodyShape.sample(rng)
    seq = MotionSequence(shape, rng)
    style = RunStyle.sample(rng, shape, speed=3.0)
    falls = plan_footfalls(shape, seq.last, style, 8.0, first=1)
    steps = falls[2:]
    assert [f.foot for f in steps] == [(1 + k) % 2 for k in range(len(steps))]
    assert np.isinf(falls[0].land) and falls[1].off == pytest.approx(0.2)  # foot 1 goes first
    steady = [f for f in steps if f.ratio == 1.0]
    assert len(steady) >= 3
    for f, nxt in zip(steps, steps[1:], strict=False):
        if f.ratio == 1.0 and nxt.ratio == 1.0:
            assert f.off < nxt.land  # a flight
            length = np.linalg.norm(nxt.xy - f.xy)
            assert length == pytest.approx(style.speed / style.cadence, abs=0.05)
    # the last two footfalls stand side by side at the start's width, and stay down
    a, b = falls[-2], falls[-1]
    assert np.isinf(a.off) and np.isinf(b.off)
    start_w = np.linalg.norm(falls[0].xy - falls[1].xy)
    assert np.linalg.norm(a.xy - b.xy) == pytest.approx(start_w, abs=1e-6)


def test_a_run_too_short_is_refused():
    rng = np.random.default_rng(0)
    shape = BodyShape.sample(rng)
    seq = MotionSequence(shape, rng)
    with pytest.raises(ValueError, match="too short to run"):
        run_tracks(shape, seq.last, rng, distance=1.0)


@pytest.mark.parametrize("speed, word", [(2.4, "jogs forward"), (3.1, "runs forward"),
                                         (3.7, "runs forward quickly")])
def test_the_words_follow_the_measured_pace(speed, word):
    assert JOG_MPS < 3.1 < FAST_MPS
    seq = _seq(11).run(distance=9.0, speed=speed)
    m, seg = seq.motion(), seq.segments[-1]
    part = m.joints[seg["start"]:seg["stop"]]
    assert action_clause("run", part, m.fps) == word


def test_the_synthetic_run_is_of_the_order_of_the_real_jog(cmu_dir):
    from msq.io import load_asf_amc

    asf = cmu_dir / "asfamc" / "02" / "02.asf"
    if not asf.is_file():
        pytest.skip(f"{asf} is not there (the CMU ASF/AMC takes of ../shared/data)")
    real = load_asf_amc(asf, asf.with_name("02_03.amc")).resample(30.0).joints.astype(np.float64)
    v = np.linalg.norm(np.diff(real[:, 0, :2], axis=0), axis=1) * 30.0
    real_pace, real_air = float(np.median(v)), float(_airborne(real).mean())
    steady, seg = _steady(_seq(0).run(speed=real_pace))
    assert 2.0 < real_pace < 3.0 and 0.35 < real_air < 0.55  # 2.63 m/s, 45.5 % airborne
    # the same pace, and flights in about 25-33 % of the frames against 45.5 %
    assert np.median(np.linalg.norm(np.diff(steady[:, 0, :2], axis=0), axis=1) * 30.0) \
        == pytest.approx(real_pace, rel=0.08)
    assert 0.5 * real_air < _airborne(steady).mean() < real_air
    # the pelvis bobs about as much as the real one's (02_03 after its first 10 frames: 12.9 cm)
    assert abs(np.ptp(steady[:, 0, 2]) - np.ptp(real[10:, 0, 2])) < 0.07
