"""Codebook statistics (msq.train.metrics; MPJPE: tests/msq/test_metrics.py)."""

from __future__ import annotations

import pytest
import torch

from msq.train.metrics import CodebookCounter, codebook_stats


def test_codebook_usage_and_perplexity() -> None:
    ids = torch.tensor([[0, 1, 2, 3, -1, -1]])
    usage, ppl = codebook_stats(ids, 8)
    assert usage == 0.5 and ppl == pytest.approx(4.0)
    assert codebook_stats(torch.full((3,), -1), 8) == (0.0, 0.0)
    c = CodebookCounter([8, 4])
    c.update([ids, torch.tensor([[1, 1, 1, -1]])])
    s = c.summary()
    assert s[0]["used"] == 4 and s[1]["used"] == 1 and s[1]["perplexity"] == pytest.approx(1.0)
