"""MotionFix reader: a torch.save'd dict with the release's keys reads into Motion pairs; the
published joblib pickle and malformed samples give errors, never an unpickle."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import torch

from msq.io.motionfix import MotionFixError, read_motionfix


def _datum(frames: int, text: str, joints: int = 52) -> dict:
    g = torch.Generator().manual_seed(frames)
    side = lambda: {"rots": torch.zeros(frames, 156), "trans": torch.zeros(frames, 3),  # noqa: E731
                    "joint_positions": torch.rand(frames, joints, 3, generator=g)}
    return {"motion_source": side(), "motion_target": side(), "text": text}


def test_reads_pairs_at_30_fps(tmp_path):
    data = {"000123": _datum(40, "raise the arm higher"), "000456": _datum(25, "walk slower")}
    torch.save(data, tmp_path / "mf.pth.tar")
    samples = list(read_motionfix(tmp_path / "mf.pth.tar"))
    assert [s.id for s in samples] == ["000123", "000456"]
    s = samples[0]
    assert s.source.fps == 30.0 and s.source.joints.shape == (40, 22, 3)
    np.testing.assert_allclose(s.target.joints, data["000123"]["motion_target"]
                               ["joint_positions"][:, :22].numpy())
    assert s.text == "raise the arm higher" and s.source.meta["side"] == "source"


class Payload:
    """An arbitrary object: weights_only must refuse to build it."""


def test_refuses_pickles_and_bad_samples(tmp_path):
    with open(tmp_path / "pickled.pth.tar", "wb") as fh:
        pickle.dump({"x": Payload()}, fh)
    with pytest.raises(MotionFixError, match="weights_only"):
        list(read_motionfix(tmp_path / "pickled.pth.tar"))
    bad = _datum(10, "x")
    del bad["motion_target"]["joint_positions"]
    torch.save({"7": bad}, tmp_path / "nojoints.pth.tar")
    with pytest.raises(MotionFixError, match="sample '7' motion_target: no 'joint_positions'"):
        list(read_motionfix(tmp_path / "nojoints.pth.tar"))
    torch.save({"8": _datum(10, "x", joints=15)}, tmp_path / "few.pth.tar")
    with pytest.raises(MotionFixError, match=r"expected \(T, >= 22, 3\)"):
        list(read_motionfix(tmp_path / "few.pth.tar"))
    with pytest.raises(FileNotFoundError):
        list(read_motionfix(tmp_path / "absent.pth.tar"))
