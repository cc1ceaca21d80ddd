"""MPJPE and codebook statistics (msq.train.metrics)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from msq.train.metrics import CodebookCounter, codebook_stats, mpjpe


def test_mpjpe_zero_and_known_offset() -> None:
    rng = np.random.default_rng(0)
    j = rng.normal(size=(10, 22, 3))
    assert mpjpe(j, j) == 0.0
    shifted = j + np.array([0.01, 0.0, 0.0])  # 1 cm everywhere
    assert mpjpe(shifted, j) == pytest.approx(10.0)
    assert mpjpe(shifted, j, root_aligned=True) == pytest.approx(0.0, abs=1e-9)


def test_mpjpe_mask_ignores_padding() -> None:
    j = np.zeros((2, 4, 22, 3))
    p = j.copy()
    p[:, 2:] += 1.0  # large error only on padded frames
    mask = np.array([[1, 1, 0, 0], [1, 1, 0, 0]], bool)
    assert mpjpe(p, j, mask) == 0.0
    with pytest.raises(ValueError, match="shapes differ"):
        mpjpe(p[:, :3], j)


def test_codebook_usage_and_perplexity() -> None:
    ids = torch.tensor([[0, 1, 2, 3, -1, -1]])
    usage, ppl = codebook_stats(ids, 8)
    assert usage == 0.5 and ppl == pytest.approx(4.0)
    assert codebook_stats(torch.full((3,), -1), 8) == (0.0, 0.0)
    c = CodebookCounter([8, 4])
    c.update([ids, torch.tensor([[1, 1, 1, -1]])])
    s = c.summary()
    assert s[0]["used"] == 4 and s[1]["used"] == 1 and s[1]["perplexity"] == pytest.approx(1.0)


def test_local_mpjpe_ignores_heading_drift_only(cmu_dir) -> None:
    """A real walk whose heading drifts (a growing yaw about the pelvis, as integrating a biased
    angular velocity gives) is wrong root-aligned but right in the body's own frame; a bent
    arm is wrong in both."""
    from msq.io import load_bvh

    j = load_bvh(cmu_dir / "131_01.bvh").resample(20).joints[:120].astype(np.float64)
    yaw = np.linspace(0.0, 0.5, len(j))[:, None]  # 0 -> 29 degrees over the window
    rel = j - j[:, :1]
    c, s = np.cos(yaw), np.sin(yaw)
    drift = np.stack([c * rel[..., 0] - s * rel[..., 1], s * rel[..., 0] + c * rel[..., 1],
                      rel[..., 2]], axis=-1) + j[:, :1]
    assert mpjpe(drift, j, root_aligned=True) > 30.0
    assert mpjpe(drift, j, local=True) == pytest.approx(0.0, abs=1e-6)
    bent = j.copy()
    bent[:, 20] += np.array([0.0, 0.0, 0.22])  # left wrist 22 cm up: 10 mm over 22 joints
    assert mpjpe(bent, j, local=True) == pytest.approx(10.0, rel=1e-6)
