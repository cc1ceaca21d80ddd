"""Skeleton MP4s (msq.skeleton_video): frame count, rate and size as asked, atomic output."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import pytest

from msq.motion import MotionError
from msq.skeleton_video import render_frames, write_video
from tests.msq.tasks_helpers import walk_motion


def test_write_video_has_every_frame_at_the_rate(tmp_path):
    motion = walk_motion(25)
    path = write_video(motion.joints, tmp_path / "walk.mp4", motion.fps, size=150, title="walk")
    reader = imageio.get_reader(path)
    assert reader.count_frames() == 25
    assert reader.get_meta_data()["fps"] == pytest.approx(20.0)
    first = reader.get_data(0)
    assert first.shape == (160, 160, 3)          # rounded up to a multiple of 16
    assert first.std() > 5                       # something was drawn, not a blank frame
    assert [p.name for p in tmp_path.iterdir()] == ["walk.mp4"]  # no temporary left


def test_frames_follow_the_motion():
    motion = walk_motion(10)
    frames = render_frames(motion.joints, size=64)
    still = render_frames(np.repeat(motion.joints[:1], 10, axis=0), size=64)
    assert np.abs(frames[0].astype(int) - frames[-1]).sum() > 0
    assert np.array_equal(still[0], still[-1])


def test_bad_inputs_write_nothing(tmp_path):
    with pytest.raises(ValueError, match="expected a .mp4 file name"):
        write_video(walk_motion(5).joints, tmp_path / "x.avi", 20)
    with pytest.raises(MotionError, match="expected shape"):
        write_video(np.zeros((5, 21, 3)), tmp_path / "x.mp4", 20)
    with pytest.raises(MotionError, match="positive number"):
        write_video(walk_motion(5).joints, tmp_path / "x.mp4", 0)
    assert list(tmp_path.iterdir()) == []
