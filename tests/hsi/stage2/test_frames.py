"""hsi.stage2.frames on real takes: the fitted start frame maps a take, wherever it is put in a
room, onto the canonical form h3d263 decodes to, and generation's start frame undoes
`place_at`."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.generators import place_at
from hsi.stage2.frames import FrameFitError, motion_frame, start_frame
from msq.io import read_motion
from msq.representation import get_representation
from msq.representation.h3d263 import leg_scale
from scenes.crop import apply_transform as apply

REP = get_representation("h3d263")


def _take(cmu_dir, name: str = "131_01.bvh", frames: int = 120) -> np.ndarray:
    return read_motion(cmu_dir / name).resample(20.0).joints[:frames].astype(np.float64)


def _moved(joints: np.ndarray, yaw: float, shift) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return joints @ rot.T + np.asarray(shift, np.float64)


@pytest.mark.parametrize("name", ["131_01.bvh", "19_14.bvh", "74_12.bvh"])
def test_the_fitted_frame_maps_a_take_onto_its_canonical_form(cmu_dir, name):
    j = _take(cmu_dir, name)
    for yaw, shift in ((0.0, (0, 0, 0)), (2.1, (3.0, -1.5, 0.0)), (-0.7, (-2.0, 4.0, 0.0))):
        moved = _moved(j, yaw, shift)
        can = REP.canonicalize(moved)
        m = motion_frame(moved, can)
        # every joint, not only the pelvis the fit used: the retarget keeps bone directions,
        # so joints sit within a few centimetres of the mapped take (bone lengths differ)
        assert np.abs(apply(m, moved[:len(can), 0]) - can[:, 0]).max() < 1e-5   # exact fit
        body = np.linalg.norm(apply(m, moved[:len(can)]) - can, axis=-1).mean()
        assert body < 0.08
        assert np.linalg.det(m[:3, :3]) ** (1 / 3) == pytest.approx(leg_scale(moved), rel=1e-6)


def test_frames_of_one_take_in_two_places_differ_by_the_move(cmu_dir):
    j = _take(cmu_dir)
    a = motion_frame(j, REP.canonicalize(j))
    moved = _moved(j, 1.3, (2.0, 1.0, 0.0))
    b = motion_frame(moved, REP.canonicalize(moved))
    x = np.random.default_rng(0).random((50, 3)) * 4
    # a scene point and the same point moved with the take land on the same start-frame spot
    np.testing.assert_allclose(apply(a, x), apply(b, _moved(x, 1.3, (2.0, 1.0, 0.0))),
                               atol=1e-4)


def test_start_frame_undoes_place_at():
    rng = np.random.default_rng(1)
    canon = rng.random((30, 22, 3)).astype(np.float32)
    canon[:, :, :2] -= canon[0, 0, :2]
    for xy, yaw in (((1.0, 2.0), 0.7), ((-3.0, 0.5), -2.5), ((0.0, 0.0), np.pi)):
        placed = place_at(canon, np.array(xy), yaw)
        back = apply(start_frame(np.array(xy), yaw), placed)
        np.testing.assert_allclose(back, canon, atol=1e-5)


def test_a_motion_that_is_not_an_image_of_its_canonical_form_is_refused(cmu_dir):
    j = _take(cmu_dir)
    can = REP.canonicalize(j)
    can[:, 0, 0] += np.linspace(0, 0.5, len(can))   # a drift no rigid move explains
    with pytest.raises(FrameFitError, match="canonical pelvis path is .* m from"):
        motion_frame(j, can)
