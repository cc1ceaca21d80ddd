"""Motion length from text (MoMask's length estimator): a small MLP from the sentence embedding
to logits over the latent length n = 1 .. max_steps (classification, not regression, so a text
that fits several lengths keeps a multi-modal distribution to sample from).

frames = n * downsample, clamped to [min_frames, max_frames]; a training target of F frames is
the class n = ceil(F / downsample) (clamped to 1 .. max_steps).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import torch
from torch import Tensor, nn
from torch.nn import functional as F


@dataclass
class LengthConfig:
    """Group `length` of configs/train/transformer.yaml; stored in the generator bundle."""

    text_dim: int = 384      # sentence embedding width (msq.text)
    hidden: int = 256        # MLP hidden width
    max_steps: int = 49      # classes: latent lengths 1 .. max_steps (49 x 4 = 196 frames)
    downsample: int = 4      # frames per latent step (the tokenizer's)
    min_frames: int = 40     # clamp of predicted frames (2 s at 20 fps, HumanML3D's minimum)
    max_frames: int = 196    # clamp of predicted frames (9.8 s at 20 fps)
    dropout: float = 0.1

    @classmethod
    def from_dict(cls, data: dict) -> LengthConfig:
        unknown = set(data) - {f.name for f in fields(cls)}
        if unknown:
            raise ValueError(f"unknown length config keys {sorted(unknown)}")
        return cls(**data)

    def to_dict(self) -> dict:
        return asdict(self)


class LengthEstimator(nn.Module):
    """Sentence embedding (B, text_dim) -> logits (B, max_steps) over latent lengths 1..n."""

    def __init__(self, config: LengthConfig | None = None) -> None:
        super().__init__()
        self.config = c = config or LengthConfig()
        if c.max_steps < 1 or c.downsample < 1 or c.min_frames > c.max_frames:
            raise ValueError(f"length config: need max_steps >= 1, downsample >= 1 and "
                             f"min_frames <= max_frames, got {c}")
        self.net = nn.Sequential(
            nn.LayerNorm(c.text_dim), nn.Linear(c.text_dim, c.hidden), nn.GELU(),
            nn.Dropout(c.dropout), nn.Linear(c.hidden, c.hidden), nn.GELU(),
            nn.Linear(c.hidden, c.max_steps))

    def forward(self, text_emb: Tensor) -> Tensor:
        if text_emb.ndim != 2 or text_emb.shape[1] != self.config.text_dim:
            raise ValueError(f"text embeddings of shape {tuple(text_emb.shape)}; the length "
                             f"estimator expects (B, {self.config.text_dim})")
        return self.net(text_emb)

    def steps_of(self, frames: Tensor) -> Tensor:
        """Frames (B,) -> class index (B,) = ceil(frames / downsample) - 1 in [0, max_steps)."""
        d = self.config.downsample
        steps = torch.div(frames.long() + d - 1, d, rounding_mode="floor")
        return steps.clamp(1, self.config.max_steps) - 1

    def loss(self, text_emb: Tensor, frames: Tensor) -> Tensor:
        """Cross-entropy of the true latent length of motions of `frames` (B,) frames."""
        return F.cross_entropy(self(text_emb), self.steps_of(frames.to(text_emb.device)))

    def accuracy(self, text_emb: Tensor, frames: Tensor) -> Tensor:
        """Fraction of exact latent-length hits of the mode."""
        hit = self(text_emb).argmax(-1) == self.steps_of(frames.to(text_emb.device))
        return hit.float().mean()

    @torch.no_grad()
    def predict(self, text_emb: Tensor, mode: str = "mode",
                generator: torch.Generator | None = None) -> Tensor:
        """(B, text_dim) -> frames (B,) int64: the most likely length ("mode") or one drawn from
        the predicted distribution ("sample", seeded by `generator`)."""
        logits = self(text_emb)
        if mode == "mode":
            idx = logits.argmax(-1)
        elif mode == "sample":
            idx = torch.multinomial(logits.softmax(-1), 1, generator=generator)[:, 0]
        else:
            raise ValueError(f"mode must be 'mode' or 'sample', got {mode!r}")
        c = self.config
        return ((idx + 1) * c.downsample).clamp(c.min_frames, c.max_frames).long()
