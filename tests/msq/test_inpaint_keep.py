"""msq.tasks.inpaint_keep on real CMU takes: the kept part comes back as given, the generated
part keeps its own shape away from the seams and meets the kept part without a jump."""

from __future__ import annotations

import numpy as np
import pytest

from msq.metrics import facing, heading_frame
from msq.rotation import rotate_z
from msq.tasks.inpaint import kept_frames
from msq.tasks.inpaint_keep import keep_frames, keep_joints, seam_step


@pytest.fixture(scope="module")
def takes(cmu_dir):
    """Two different real walks of 120 frames at 20 fps: the source and a 'generated' stand-in
    that starts 1 m away, turned 40 degrees, as a model's output drifts."""
    from msq.io import load_bvh

    src = load_bvh(cmu_dir / "131_01.bvh").resample(20).joints[:120].astype(np.float64)
    other = load_bvh(cmu_dir / "19_14.bvh").resample(20).joints.astype(np.float64)
    other = np.concatenate([other, other[::-1], other])[:120]
    gen = rotate_z(other - other[:1, :1], np.full(120, np.radians(40.0))) + np.array([1.0, 0.5, 0])
    gen[..., 2] = other[..., 2]
    return src, gen


@pytest.mark.parametrize("mode", ["prefix", "suffix", "inbetween"])
def test_kept_frames_are_the_source_and_seams_are_smooth(takes, mode):
    src, gen = takes
    kept = kept_frames(len(src), mode)
    out = keep_frames(gen, src, kept, blend=5)
    np.testing.assert_array_equal(out[kept], src[kept])
    jump, median = seam_step(out, kept)
    raw, _ = seam_step(np.where(kept[:, None, None], src, gen), kept)
    assert raw > 500.0                    # pasted as is, the drifted stand-in jumps metres
    assert jump < 4 * median + 20.0, (jump, median)
    # beyond the blend the generated frames keep their own pose, only turned and moved
    far = ~kept.copy()
    for t in np.flatnonzero(kept[1:] != kept[:-1]):
        far[max(t - 6, 0): t + 8] = False
    np.testing.assert_allclose(heading_frame(out[far]), heading_frame(gen[far]), atol=1e-9)


def test_heights_stay_the_motions_own(takes):
    src, gen = takes
    out = keep_frames(gen, src, kept_frames(len(src), "suffix"), blend=0)
    free = ~kept_frames(len(src), "suffix")
    np.testing.assert_allclose(out[free][..., 2], gen[free][..., 2], atol=1e-9)


@pytest.mark.parametrize("kept", [(0, 1, 2, 4, 5, 7, 8, 10, 11), (0, 3, 6, 9, 12, 13, 14, 15,
                                                                   16, 17, 18, 19, 20, 21)])
def test_kept_joints_are_the_source_and_the_rest_rides_on_its_pelvis(takes, kept):
    src, gen = takes
    out = keep_joints(gen, src, kept)
    np.testing.assert_array_equal(out[:, list(kept)], src[:, list(kept)])
    free = [j for j in range(22) if j not in kept]
    rel_out = rotate_z(out - src[:, :1], -facing(src))[:, free]
    rel_gen = rotate_z(gen - gen[:, :1], -facing(gen))[:, free]
    np.testing.assert_allclose(rel_out, rel_gen, atol=1e-9)


@pytest.mark.parametrize("mode", ["prefix", "suffix", "inbetween", "upper", "lower"])
def test_kept_part_change_reads_the_kept_part_only(takes, mode):
    """`kept_part_change` (what `msq inpaint cleanup=true` prints): a change of the regenerated
    part costs nothing, a 1 cm move of the kept part costs 10 mm."""
    from msq.motion import Motion
    from msq.tasks.inpaint import kept_part, kept_part_change

    src = Motion(takes[0].astype(np.float32), 20.0)
    rows, cols = kept_part(mode, src.num_frames)
    kept = np.zeros(src.joints.shape[:2], bool)
    kept[rows, cols] = True
    moved_rest = src.joints + np.where(kept[..., None], 0.0, 0.3).astype(np.float32)
    moved_kept = src.joints + np.where(kept[..., None], [0.01, 0.0, 0.0], 0.0).astype(np.float32)
    assert 0 < kept.mean() < 1
    assert kept_part_change(src, src.copy(joints=moved_rest), mode) == pytest.approx(0.0)
    assert kept_part_change(src, src.copy(joints=moved_kept), mode) == pytest.approx(10.0,
                                                                                     abs=1e-3)
