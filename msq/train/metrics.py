"""Tokenizer metrics: reconstruction MPJPE in millimetres (global, root-aligned, local:
msq.metrics.mpjpe) and codebook statistics.

MPJPE compares joints decoded from the reconstructed features with joints decoded from the input
features by the same representation (for h3d263 that is the canonical body, as `recover_from_ric`
gives it), so representation round-off does not count as tokenizer error.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from msq.metrics import mpjpe


def codebook_stats(ids: torch.Tensor | np.ndarray, codebook_size: int) -> tuple[float, float]:
    """`(usage, perplexity)` of one scale's ids (any shape, -1 = padding): usage is the fraction
    of the codebook used at least once, perplexity exp(entropy) of the code histogram."""
    flat = np.asarray(ids).reshape(-1)
    flat = flat[flat >= 0]
    if flat.size == 0:
        return 0.0, 0.0
    counts = np.bincount(flat, minlength=codebook_size).astype(np.float64)
    p = counts[counts > 0] / flat.size
    return float((counts > 0).sum() / codebook_size), float(np.exp(-(p * np.log(p)).sum()))


@dataclass
class CodebookCounter:
    """Accumulates per-scale code histograms over many batches."""

    sizes: Sequence[int]
    counts: list[np.ndarray] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.counts = [np.zeros(int(s), np.int64) for s in self.sizes]

    def update(self, ids: Sequence[torch.Tensor]) -> None:
        for c, i in zip(self.counts, ids, strict=True):
            flat = np.asarray(i.cpu()).reshape(-1)
            c += np.bincount(flat[flat >= 0], minlength=len(c))

    def summary(self) -> list[dict[str, float]]:
        out = []
        for c in self.counts:
            total = max(int(c.sum()), 1)
            p = c[c > 0] / total
            out.append({"usage": float((c > 0).mean()), "used": int((c > 0).sum()),
                        "size": len(c), "perplexity": float(np.exp(-(p * np.log(p)).sum()))})
        return out


@torch.no_grad()
def evaluate_reconstruction(model, feats: torch.Tensor, lengths: torch.Tensor,
                            batch_size: int = 64, scales: Sequence[int] | None = None
                            ) -> dict[str, object]:
    """MPJPE (mm: global, root-aligned, local), the pelvis position error (mm, `pelvis_mm`:
    where the body is, which global MPJPE includes and root-aligned removes) and codebook
    statistics of `model` on windows
    `feats (N, T, D)` raw with `lengths (N,)`. `scales` decodes only that subset (None = all)."""
    model.eval()
    rep = model.representation
    counter = CodebookCounter(model.codebook_sizes)
    err_g, err_r, err_l, err_p, frames = 0.0, 0.0, 0.0, 0.0, 0
    for a in range(0, len(feats), batch_size):
        x, n = feats[a:a + batch_size], lengths[a:a + batch_size]
        ids = model.encode(x, n)
        counter.update(ids)
        rec = model.decode(ids, scales=scales, lengths=n)
        for b in range(len(x)):
            k = int(n[b])
            j_true = rep.decode(x[b, :k].numpy())
            j_rec = rep.decode(rec[b, :k].numpy())
            err_g += mpjpe(j_rec, j_true) * k
            err_r += mpjpe(j_rec, j_true, root_aligned=True) * k
            err_l += mpjpe(j_rec, j_true, local=True) * k
            err_p += float(np.linalg.norm(j_rec[:, 0] - j_true[:, 0], axis=-1).sum()) * 1000.0
            frames += k
    return {"mpjpe_mm": err_g / max(frames, 1), "mpjpe_root_mm": err_r / max(frames, 1),
            "mpjpe_local_mm": err_l / max(frames, 1), "pelvis_mm": err_p / max(frames, 1),
            "frames": frames, "windows": len(feats), "codebook": counter.summary()}
