"""Quality measures: each check passes on clean motion and fails on the defect it names."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.parametric_body import BodyShape, PoseTracks, assemble
from hsi.synth.quality import (
    MAX_ACCELERATION,
    accelerations,
    bone_length_std,
    check_motion,
    foot_contacts,
    gait_metrics,
    runs,
    stance_sliding,
    walking_phase,
)
from hsi.synth.walk import synth_walk

FPS = 30.0


@pytest.fixture(scope="module")
def shape() -> BodyShape:
    return BodyShape.from_height(1.70)


@pytest.fixture(scope="module")
def standing(shape) -> np.ndarray:
    return assemble(shape, PoseTracks.standing(shape, 60)).astype(np.float64)


def _heights(shape):
    return (shape.ankle_height, shape.toe_height)


def test_runs():
    assert runs(np.array([0, 1, 1, 0, 1], bool)) == [(1, 3), (4, 5)]
    assert runs(np.zeros(3, bool)) == []


def test_clean_standing_passes(shape, standing):
    report = check_motion(standing, FPS, foot_heights=_heights(shape), require_contacts=True)
    assert report.passed, report.summary()
    assert report.num_stances == 2 and report.sliding_max < 1e-6
    assert report.planted_height_max < 1e-6 and report.bone_std_max < 1e-6


def test_bone_jitter_fails(shape, standing):
    noisy = standing + np.random.default_rng(0).normal(size=standing.shape) * 0.004
    assert bone_length_std(noisy)[1:].max() > 0.001
    report = check_motion(noisy, FPS, foot_heights=_heights(shape))
    assert any("bone length" in f for f in report.failures)


def test_floating_feet_fail(shape, standing):
    raised = standing + [0.0, 0.0, 0.025]  # 2.5 cm up: still "in contact", not planted
    report = check_motion(raised, FPS, foot_heights=_heights(shape))
    assert any("planted" in f for f in report.failures)
    higher = standing + [0.0, 0.0, 0.05]  # no contact at all: only require_contacts sees it
    assert check_motion(higher, FPS, foot_heights=_heights(shape)).passed
    report = check_motion(higher, FPS, foot_heights=_heights(shape), require_contacts=True)
    assert any("no foot contact" in f for f in report.failures)


def test_sliding_stance_fails(shape):
    n = 60
    tr = PoseTracks.standing(shape, n)
    tr.ankles[:, 0, 1] += np.linspace(0.0, 0.06, n)  # the left foot creeps 6 cm at 3 cm/s
    tr.pelvis[:, 1] += np.linspace(0.0, 0.03, n)
    j = assemble(shape, tr)
    contacts = foot_contacts(j, FPS, _heights(shape))
    assert contacts.all()  # slow enough to count as planted
    drift = {foot: d for foot, _, _, d in stance_sliding(j, contacts, _heights(shape))}
    assert drift[0] == pytest.approx(0.06, abs=0.002) and drift[1] < 1e-6
    assert any("sliding" in f for f in check_motion(j, FPS, foot_heights=_heights(shape)).failures)


def test_velocity_jump_fails(shape, standing):
    jumped = standing.copy()
    jumped[30:] += [0.0, 0.2, 0.0]  # a 20 cm teleport between two frames
    assert accelerations(jumped, FPS).max() > MAX_ACCELERATION
    report = check_motion(jumped, FPS, foot_heights=_heights(shape))
    assert any("acceleration" in f for f in report.failures)


def test_gait_metrics_on_a_synthetic_walk(shape):
    rng = np.random.default_rng(0)
    m = synth_walk(np.array([[0.0, 0.0], [0.0, 5.0]]), shape, rng)
    a, b = walking_phase(m.joints, m.fps)
    assert 0 < a < b < len(m)
    g = gait_metrics(m.joints, m.fps, foot_heights=m.meta["foot_heights"])
    assert all(np.isfinite(v) for v in g.values()), g
    style = m.meta["style"]
    assert g["speed"] == pytest.approx(style["speed"], rel=0.25)
    assert g["step_length"] * g["cadence"] / 60 == pytest.approx(g["speed"], rel=1e-6)


def test_real_takes_set_the_acceleration_bound(cmu_dir):
    from msq.io import load_bvh

    for take, speed in (("131_01", 1.04), ("131_02", 0.27)):
        m = load_bvh(cmu_dir / f"{take}.bvh").resample(FPS)
        p99 = np.percentile(accelerations(m.joints, m.fps), 99)
        assert MAX_ACCELERATION <= p99 < 130.0  # the documented bound is below both takes' p99
        g = gait_metrics(m.joints, m.fps)
        assert g["speed"] == pytest.approx(speed, abs=0.05)
        assert 100 < g["cadence"] < 140
