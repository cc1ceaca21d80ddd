"""The synthesis body: shapes, two-bone IK, assembly and joint-limit checks."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.parametric_body import (
    MAX_REACH,
    BodyShape,
    PoseTracks,
    assemble,
    clamp_reach,
    elbow_flexion,
    joint_limits_ok,
    knee_flexion,
    max_pelvis_height,
    reach_violation,
    two_bone_ik,
)
from msq.skeleton import JOINT_INDEX as J
from msq.skeleton import bone_lengths


def test_shape_from_height_and_sample():
    for h in (1.55, 1.70, 1.90):
        assert BodyShape.from_height(h).stature == pytest.approx(h, abs=1e-9)
    a = BodyShape.sample(np.random.default_rng(3))
    b = BodyShape.sample(np.random.default_rng(3))
    np.testing.assert_array_equal(a.lengths, b.lengths)
    shapes = [BodyShape.sample(np.random.default_rng(s)) for s in range(40)]
    statures = [s.stature for s in shapes]
    assert min(statures) >= 1.55 and max(statures) <= 1.90
    ratio = [s.leg_length / s.stature for s in shapes]
    assert np.ptp(ratio) > 0.01  # proportions vary, not only the size
    assert np.ptp([s.hip_width for s in shapes]) > 0.01
    s = BodyShape.from_height(1.70)
    assert 0.10 < s.hip_width < 0.18 and 0.25 < s.shoulder_width < 0.40
    assert 0.85 < s.pelvis_height_standing < 1.05


def test_two_bone_ik_lengths_pole_and_clamp():
    rng = np.random.default_rng(0)
    root = rng.normal(size=(50, 3))
    target = root + rng.normal(size=(50, 3)) * 0.4
    pole = rng.normal(size=(50, 3))
    l1, l2 = 0.42, 0.40
    mid = two_bone_ik(root, target, l1, l2, pole)
    end, violation = clamp_reach(root, target, l1, l2)
    np.testing.assert_allclose(np.linalg.norm(mid - root, axis=1), l1, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(end - mid, axis=1), l2, atol=1e-9)
    reach = np.linalg.norm(target - root, axis=1)
    ok = reach < MAX_REACH * (l1 + l2)
    np.testing.assert_allclose(end[ok], target[ok], atol=1e-9)
    np.testing.assert_allclose(violation[~ok], reach[~ok] - MAX_REACH * (l1 + l2), atol=1e-9)
    # the middle joint lies on the pole's side of the root -> end line
    d = (end - root) / np.linalg.norm(end - root, axis=1, keepdims=True)
    side = (mid - root) - np.sum((mid - root) * d, axis=1, keepdims=True) * d
    assert np.all(np.sum(side * pole, axis=1) > 0)


def test_two_bone_ik_out_of_reach_never_straight():
    root = np.zeros((1, 3))
    mid = two_bone_ik(root, np.array([[0.0, 0.0, -3.0]]), 0.4, 0.4, np.array([[0.0, 1.0, 0.0]]))
    assert mid[0, 1] > 0  # still bent forward, towards the pole


def _random_tracks(shape: BodyShape, n: int, rng: np.random.Generator) -> PoseTracks:
    tr = PoseTracks.standing(shape, n)
    tr.pelvis_yaw = rng.uniform(-3, 3, n)
    tr.pelvis_pitch = rng.uniform(-0.3, 0.5, n)
    tr.pelvis_roll = rng.uniform(-0.2, 0.2, n)
    tr.spine_flex = rng.uniform(-0.2, 0.5, (n, 3))
    tr.spine_twist = rng.uniform(-0.5, 0.5, n)
    tr.spine_side = rng.uniform(-0.3, 0.3, n)
    tr.neck_flex, tr.head_flex = rng.uniform(-0.4, 0.4, n), rng.uniform(-0.4, 0.4, n)
    tr.ankles = tr.ankles + rng.normal(size=(n, 2, 3)) * 0.2
    tr.foot_pitch = rng.uniform(-0.8, 0.4, (n, 2))
    tr.shoulder_flex = rng.uniform(-0.8, 1.5, (n, 2))
    tr.shoulder_abd = rng.uniform(0.0, 1.2, (n, 2))
    tr.elbow_flex = rng.uniform(0.0, 2.0, (n, 2))
    return tr


def test_assemble_bone_lengths_are_constant():
    rng = np.random.default_rng(1)
    shape = BodyShape.sample(rng)
    joints = assemble(shape, _random_tracks(shape, 200, rng))
    assert joints.shape == (200, 22, 3) and joints.dtype == np.float32
    np.testing.assert_allclose(bone_lengths(joints.astype(np.float64))[:, 1:],
                               np.broadcast_to(shape.lengths[1:], (200, 21)), atol=2e-6)


def test_standing_pose_conventions():
    shape = BodyShape.from_height(1.75)
    joints = assemble(shape, PoseTracks.standing(shape, 2)).astype(np.float64)
    j = joints[0]
    assert j[J["l_hip"], 0] < j[J["pelvis"], 0] < j[J["r_hip"], 0]  # right hand towards +x
    assert j[J["l_foot"], 1] > j[J["l_ankle"], 1]                    # faces +y
    assert j[J["l_ankle"], 2] == pytest.approx(shape.ankle_height, abs=1e-6)
    assert j[J["l_foot"], 2] == pytest.approx(shape.toe_height, abs=1e-6)
    assert j[J["head"], 2] + 0.10 == pytest.approx(shape.stature, abs=0.03)
    assert joint_limits_ok(joints)["ok"]
    # yaw +90 deg turns the body counter-clockwise: it then faces -x
    turned = assemble(shape, PoseTracks.standing(shape, 2, yaw=np.pi / 2))[0]
    assert turned[J["l_foot"], 0] < turned[J["l_ankle"], 0] - 0.05


def test_wrist_targets_reach():
    shape = BodyShape.from_height(1.70)
    tr = PoseTracks.standing(shape, 3)
    thigh = np.array([[-0.15, 0.25, 1.1], [0.15, 0.25, 1.1]])
    tr.wrist_targets = np.tile(thigh, (3, 1, 1))
    j = assemble(shape, tr)
    np.testing.assert_allclose(j[:, [J["l_wrist"], J["r_wrist"]]], tr.wrist_targets, atol=1e-5)
    assert (elbow_flexion(j) > 0).all()


def test_limits_flag_hyperextension():
    shape = BodyShape.from_height(1.70)
    j = assemble(shape, PoseTracks.standing(shape, 1)).astype(np.float64)
    assert knee_flexion(j)[0, 0] > 0
    bad = j.copy()
    knee_fwd = bad[0, J["l_knee"]] - bad[0, J["l_hip"]]
    bad[0, J["l_knee"]] = bad[0, J["l_hip"]] + knee_fwd * [1, -1, 1] - [0, 0.1, 0]  # backwards
    assert knee_flexion(bad)[0, 0] < -2 and not joint_limits_ok(bad)["knee_ok"]
    bent_back = j.copy()
    e, w = J["l_elbow"], J["l_wrist"]
    fore = bent_back[0, w] - bent_back[0, e]
    bent_back[0, w] = bent_back[0, e] + np.linalg.norm(fore) * np.array([0, -0.6, -0.8])
    assert elbow_flexion(bent_back)[0, 0] < -2 and not joint_limits_ok(bent_back)["elbow_ok"]


def test_max_pelvis_height_keeps_targets_reachable():
    rng = np.random.default_rng(2)
    shape = BodyShape.sample(rng)
    tr = PoseTracks.standing(shape, 50)
    tr.ankles[:, 0, 1] += np.linspace(-0.4, 0.4, 50)  # a stride opening and closing
    tr.ankles[:, 1, 1] -= np.linspace(-0.4, 0.4, 50)
    flex = np.full(50, np.radians(15.0))
    tr.pelvis[:, 2] = max_pelvis_height(shape, tr, flex)
    assert np.abs(reach_violation(shape, tr)).max() == 0.0
    j = assemble(shape, tr)
    np.testing.assert_allclose(j[:, [7, 8]], tr.ankles, atol=1e-5)
    np.testing.assert_allclose(knee_flexion(j).min(axis=1), 15.0, atol=0.5)
