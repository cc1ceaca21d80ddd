"""Length estimator: learns a text -> length mapping, frame/step conversions, sampling, errors."""

from __future__ import annotations

import pytest
import torch

from msq.length import LengthConfig, LengthEstimator
from msq.text import TextEncoder

CAPTIONS = {"a person takes one quick step": 40, "someone jumps once": 48,
            "a person walks around the room for a long time": 180,
            "a man jogs in a big circle and then keeps running": 196,
            "a person waves": 60, "someone walks forward, turns and walks back": 120}


def test_learns_text_to_length() -> None:
    torch.manual_seed(0)
    sentence, _, _ = TextEncoder().encode(list(CAPTIONS))
    frames = torch.tensor(list(CAPTIONS.values()))
    est = LengthEstimator(LengthConfig(hidden=64, dropout=0.0))
    opt = torch.optim.Adam(est.parameters(), lr=3e-3)
    first = float(est.loss(sentence, frames).detach())
    for _ in range(150):
        opt.zero_grad()
        est.loss(sentence, frames).backward()
        opt.step()
    assert float(est.loss(sentence, frames).detach()) < 0.1 * first
    est.eval()
    # 40, 48, 60, 120, 180, 196 are whole latent steps: the mode gives them back exactly
    assert est.predict(sentence).tolist() == frames.tolist()
    assert float(est.accuracy(sentence, frames)) == 1.0
    # sampling from a confident distribution lands on the same lengths; seeded draws repeat
    g1, g2 = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    a = est.predict(sentence, "sample", g1)
    assert torch.equal(a, est.predict(sentence, "sample", g2))
    assert (a - frames).abs().max() <= 8


def test_steps_and_clamping() -> None:
    est = LengthEstimator(LengthConfig(text_dim=8, max_steps=49, min_frames=40, max_frames=196))
    assert est.steps_of(torch.tensor([1, 4, 5, 196, 500])).tolist() == [0, 0, 1, 48, 48]
    with torch.no_grad():  # all mass on class 0 (1 step = 4 frames): clamped up to min_frames
        est.net[-1].weight.zero_()
        est.net[-1].bias.copy_(torch.arange(49, 0, -1).float())
    assert est.predict(torch.randn(3, 8)).tolist() == [40, 40, 40]
    with torch.no_grad():
        est.net[-1].bias.copy_(torch.arange(49).float())
    assert est.predict(torch.randn(2, 8)).tolist() == [196, 196]


def test_bad_input() -> None:
    est = LengthEstimator(LengthConfig(text_dim=8))
    with pytest.raises(ValueError, match=r"expects \(B, 8\)"):
        est(torch.randn(2, 7))
    with pytest.raises(ValueError, match="mode must be"):
        est.predict(torch.randn(1, 8), "mean")
    with pytest.raises(ValueError, match="min_frames <= max_frames"):
        LengthEstimator(LengthConfig(min_frames=200, max_frames=100))
    with pytest.raises(ValueError, match="unknown length config keys"):
        LengthConfig.from_dict({"hiden": 3})
