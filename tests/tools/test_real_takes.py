"""tools/real_takes.py: the mirror image of a real take is a body of the same bones walking the
mirrored path, and the held-out takes never reach the training folder."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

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
