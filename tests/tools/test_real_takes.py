"""tools/real_takes.py: the mirror image of a real take is a body of the same bones walking the
mirrored path, and the held-out takes never reach the training folder."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))

import real_takes  # noqa: E402


def test_mirror_swaps_sides_and_keeps_bones(cmu_dir):
    from msq.io import load_bvh
    from msq.skeleton import JOINT_INDEX, bone_lengths

    j = load_bvh(cmu_dir / "131_01.bvh").resample(20).joints.astype(np.float64)
    m = real_takes.mirrored(j)
    np.testing.assert_allclose(real_takes.mirrored(m), j)
    np.testing.assert_allclose(np.sort(bone_lengths(m), axis=-1), np.sort(bone_lengths(j), axis=-1),
                               atol=1e-9)
    left, right = JOINT_INDEX["l_wrist"], JOINT_INDEX["r_wrist"]
    np.testing.assert_allclose(m[:, left, 0], -j[:, right, 0])
    np.testing.assert_allclose(m[:, left, 1:], j[:, right, 1:])


def test_write_leaves_the_held_out_takes_out(cmu_dir, tmp_path):
    real_takes.write(cmu_dir, tmp_path)
    names = {p.stem for p in tmp_path.glob("*.npz")}
    held = set(real_takes.HELD_BVH + real_takes.HELD_AMC)
    assert names and not {n.replace("cmu_", "").replace("_mirror", "") for n in names} & held
    assert "cmu_02_01_mirror" in names and "cmu_131_01" in names


def test_a_faster_take_keeps_its_poses_and_moves_faster(cmu_dir):
    from msq.io import load_bvh

    j = load_bvh(cmu_dir / "131_01.bvh").resample(30).joints.astype(np.float64)
    fast, slow = real_takes.faster(j, 30.0, 1.25), real_takes.faster(j, 30.0, 0.8)
    assert abs(len(fast) - len(j) / 1.25) <= 2 and abs(len(slow) - len(j) / 0.8) <= 2
    assert real_takes.faster(j, 30.0, 1.0) is j

    def path(x):  # pelvis path length on the floor
        return np.linalg.norm(np.diff(x[:, 0, :2], axis=0), axis=-1).sum()

    # the same path in less time: mean speed scales by the factor
    np.testing.assert_allclose(path(fast), path(j), rtol=0.02)
    speed = path(j) / (len(j) / 30.0)
    np.testing.assert_allclose(path(fast) / (len(fast) / 30.0), 1.25 * speed, rtol=0.03)
    np.testing.assert_allclose(path(slow) / (len(slow) / 30.0), 0.8 * speed, rtol=0.03)
    with pytest.raises(ValueError, match=r"factor\(s\) \[0.1\]: expected one or more in 0.25"):
        real_takes.faster(j, 30.0, 0.1)


def test_a_retargeted_take_has_the_shape_bones_and_keeps_its_feet_on_the_floor(cmu_dir):
    from hsi.synth.parametric_body import BodyShape
    from msq.io import load_bvh
    from msq.skeleton import FEET, bone_lengths

    j = load_bvh(cmu_dir / "131_01.bvh").resample(30).joints.astype(np.float64)
    shape = BodyShape.sample(np.random.default_rng(3), height=1.60)
    r = real_takes.retargeted(j, shape.lengths)
    np.testing.assert_allclose(bone_lengths(r)[:, 1:], np.broadcast_to(shape.lengths[1:],
                                                                        (len(r), 21)), atol=1e-6)
    assert r[:, FEET, 2].min() == pytest.approx(j[:, FEET, 2].min(), abs=1e-9)
    # a smaller body covers a shorter path (the path scales with the legs)
    step = np.linalg.norm(r[-1, 0, :2] - r[0, 0, :2]) / np.linalg.norm(j[-1, 0, :2] - j[0, 0, :2])
    legs = lambda x: np.median(np.linalg.norm(x[:, 5] - x[:, 2], axis=-1)  # noqa: E731
                               + np.linalg.norm(x[:, 8] - x[:, 5], axis=-1))
    assert step == pytest.approx(legs(r) / legs(j), rel=1e-6)


def test_write_adds_speeds_and_bodies(cmu_dir, tmp_path):
    n = real_takes.write(cmu_dir, tmp_path, speeds=(1.0, 1.25), bodies=1)
    names = {p.stem for p in tmp_path.glob("*.npz")}
    assert n == len(names) == 56 * 4
    assert {"cmu_131_01", "cmu_131_01_x1.25", "cmu_131_01_body0",
            "cmu_131_01_mirror_x1.25_body0"} <= names
    for speeds, bodies, match in [((9.0,), 0, r"speed factor\(s\) \[9.0\]"),
                                  ((), 0, "expected one or more"),
                                  ((1.25, 1.2500001), 0, "name the same files"),
                                  ((1.0,), -1, "bodies=-1")]:
        with pytest.raises(ValueError, match=match):
            real_takes.write(cmu_dir, tmp_path / "bad", speeds=speeds, bodies=bodies)
    assert not (tmp_path / "bad").exists()
    assert real_takes.check_augment((1.0, 1.0, 0.8), 0) == (1.0, 0.8)  # written once


def test_retarget_refuses_bad_bones():
    j = np.zeros((4, 22, 3))
    for lengths in (np.ones(21), np.zeros(22) + np.r_[0, np.zeros(21)], np.full(22, np.nan)):
        with pytest.raises(ValueError, match="bone lengths of shape"):
            real_takes.retargeted(j, lengths)
    with pytest.raises(ValueError, match=r"joints of shape \(4, 24, 3\)"):
        real_takes.retargeted(np.zeros((4, 24, 3)), np.ones(22))
