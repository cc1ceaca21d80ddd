"""Sit / lie realism measures: definitions on known signals, the real takes (when
../shared/data/cmu is there), and the bench section."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble
from hsi.synth.quality import foot_contacts, runs
from hsi.synth.realism import (
    REAL_FPS,
    knee_flexion,
    load_real,
    measure_lie_rise,
    measure_sit_stand,
    sit_lie_tables,
    transition_time,
    trunk_pitch,
)
from hsi.synth.sit import plan_sit, synth_sit_down, synth_stand_up
from scenes.furniture import support_surface


def _pose(**tracks) -> np.ndarray:
    shape = BodyShape.from_height(1.7)
    tr = PoseTracks.standing(shape, 1)
    return assemble(shape, tr.copy(**{k: np.asarray(v, float) for k, v in tracks.items()}))


def test_transition_time_of_a_linear_ramp():
    x = np.r_[np.zeros(10), np.linspace(0.0, 1.0, 31), np.ones(10)]
    d, t10, t90 = transition_time(x, 30.0, 0, len(x) - 1, 0.0, 1.0)
    assert d == pytest.approx(0.8, abs=1e-6) and t10 == pytest.approx((10 + 3) / 30)
    assert np.isnan(transition_time(x, 30.0, 0, 20, 0.0, 1.0)[0])  # never reaches 90 %


def test_angle_conventions():
    upright = _pose()
    assert abs(trunk_pitch(upright)[0]) < 6.0
    assert np.all(knee_flexion(upright) < 12.0)
    forward = _pose(pelvis_pitch=[math.radians(30)])
    assert 20 < trunk_pitch(forward)[0] < 32
    supine = _pose(pelvis_pitch=[-math.pi / 2], pelvis_yaw=[1.0])
    assert -95 < trunk_pitch(supine)[0] < -80  # lying on the back, whatever the yaw


def test_synthetic_sit_and_stand_measures():
    raw = support_surface("chair")[0]
    shape = BodyShape.from_height(1.7)
    rng = np.random.default_rng(0)
    plan = plan_sit(raw, shape, rng, posture="upright")
    down = synth_sit_down(raw, shape, rng, plan=plan, hold_s=1.0)
    up = synth_stand_up(raw, shape, rng, plan=plan, hold_s=0.0)
    r = measure_sit_stand(np.concatenate([down.joints, up.joints[1:]]), 30.0, raw.height)
    assert 0.3 < r.descent_s < 0.8 and 0.6 < r.rise_s < 1.4
    assert r.peak_lean_rise_deg > r.seated_lean_deg + 10
    assert 0.15 < r.pelvis_above_seat_m < 0.19 and not r.seat_estimated
    assert 75 < r.seated_knee_deg < 115
    assert abs(r.seated_lean_deg - plan.seated_lean) < 3.0


def test_19_14_true_rate_is_60_fps(cmu_dir):
    """At 60 fps the run before the sit is a slow jog (about 1 m/s, ground contacts of ~0.3
    s); read at the header's 120 fps it would be 1.9 m/s with 0.15 s contacts, which no
    jogger shows (module docstring of hsi.synth.realism)."""
    assert REAL_FPS["19_14"] == 60.0
    m = load_real(cmu_dir, "19_14")
    run = m.joints[:int(0.9 * m.fps)].astype(np.float64)
    speed = np.linalg.norm(run[-1, 0, :2] - run[0, 0, :2]) / (len(run) / m.fps)
    assert 0.6 < speed < 1.3
    contact = foot_contacts(run, m.fps, (0.0626, 0.0193))
    stances = [(b - a) / m.fps for s in range(2) for a, b in runs(contact[:, s]) if b - a > 5]
    assert stances and all(0.25 < s < 0.4 for s in stances), stances


def test_real_sit_and_stand_19_14(cmu_dir):
    m = load_real(cmu_dir, "19_14")
    r = measure_sit_stand(m.joints, m.fps)
    assert r.seat_estimated and 0.42 < r.seat_height_m < 0.56
    assert 0.3 < r.descent_s < 0.6 and 0.8 < r.rise_s < 1.3
    assert 85 < r.seated_knee_deg < 110
    assert 0.15 < r.pelvis_above_seat_m < 0.23
    assert r.peak_lean_rise_deg > 45


def test_real_get_up_140_09(cmu_dir):
    m = load_real(cmu_dir, "140_09")
    r = measure_lie_rise(m.joints, m.fps)
    assert r.lying_pitch_deg < -80
    assert 0.8 < r.trunk_raise_s < 1.3
    assert 2.5 < r.total_s < 4.5
    assert 0.03 < r.lying_pelvis_above_m < 0.1


def test_bench_section_without_real_data():
    tables = sit_lie_tables(None, n=2, seed=1)
    assert len(tables) == 3
    (t1, h1, rows1), (t2, h2, rows2), (t3, h3, rows3) = tables
    assert len(h1) == 4 and len(rows1) == 7  # no real columns
    assert rows3[-1][1] == rows3[-1][2] == "6"  # every motion passes every check


def test_bench_section_with_real_data(cmu_dir):
    (_, head, rows), (_, head2, rows2), _ = sit_lie_tables(cmu_dir, n=6, seed=0)
    assert "real 19_14" in head and "real 74_12" in head and "real 140_09" in head2
    verdict = {r[0]: r[-1] for r in rows + rows2}
    # a small n for speed: only the figures whose synthetic spread is narrow are asserted
    # here; tools/bench_synth_realism.py prints the full table (n=12 by default)
    for key in ("rise, pelvis 10-90 % (s)", "pelvis above the seat (cm)",
                "trunk raise, pitch 10-90 % to vertical (s)", "trunk pitch lying (deg)"):
        assert verdict[key].startswith("yes"), (key, verdict[key])
    assert verdict["pelvis above the lying surface (cm)"].startswith("not compared")
