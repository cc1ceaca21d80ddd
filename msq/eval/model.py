"""The contrastive text-motion evaluator network (TMR-style, Petrovich et al. 2023), small.

    motion: h3d263 features (B, T, 263) at 20 fps, raw -> normalised with the training-set
            mean/std -> Linear -> residual 1-D conv blocks (two of them halve the time axis)
            -> mean over real frames only (length mask) -> Linear -> L2-normalise   (B, E)
    text:   frozen msq.text.TextEncoder sentence embedding (B, 384, MiniLM) -> MLP
            -> L2-normalise                                                         (B, E)

Training loss: symmetric InfoNCE over the batch with temperature `tau`, optionally with TMR's
filtering: a negative whose *caption* is nearly the same as the positive's (cosine of the frozen
sentence embeddings above `filter_threshold`) is removed from the softmax, since it is not a
true negative (the crude corpus repeats captions verbatim).

The normalisation stats live in the config (and so in `config.json`), not in the weights.

A checkpoint folder (`EVALUATOR_FORMAT`, files by msq.checkpoint) holds `model.safetensors`
(float32 weights) and `config.json` (format "msq-eval": the `EvaluatorConfig` with the
normalisation stats, plus what the trainer adds: the text model, a training summary).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from msq.checkpoint import (
    CONFIG_NAME,
    FolderFormat,
    build,
    load_weights,
    read_config,
    read_section,
    save_pretrained,
)
from msq_hsi.paths import checkpoint_path

EVALUATOR_FORMAT = FolderFormat(
    "msq-eval", "evaluator",
    "an evaluator folder holds config.json and model.safetensors; train one with "
    "python -m msq.eval.train_evaluator")


@dataclass
class EvaluatorConfig:
    """configs/eval/evaluator.yaml `model:`."""

    feature_dim: int = 263
    fps: float = 20.0
    text_dim: int = 384                # msq.text.TextEncoder sentence width (MiniLM)
    width: int = 128                   # conv channels
    blocks: int = 4                    # residual conv blocks
    downsample_blocks: int = 2         # the first N blocks halve the time axis
    kernel: int = 5
    text_hidden: int = 384
    embed_dim: int = 256
    dropout: float = 0.1
    temperature: float = 0.1           # InfoNCE tau (TMR's value)
    filter_threshold: float = 0.95     # drop negatives whose captions are this similar; >1 = off
    std_floor: float = 0.01            # floor of the normalisation std (constant channels)
    mean: list[float] = field(default_factory=list)  # (feature_dim,) training-set stats
    std: list[float] = field(default_factory=list)


class ConvBlock(nn.Module):
    """Pre-norm residual block: LayerNorm over channels -> GELU -> Conv1d, optionally halving
    time. Every operation is per frame or masked, so padding never changes a real frame."""

    def __init__(self, width: int, kernel: int, downsample: bool, dropout: float) -> None:
        super().__init__()
        self.norm = nn.LayerNorm(width)
        self.conv = nn.Conv1d(width, width, kernel, padding=kernel // 2)
        self.drop = nn.Dropout(dropout)
        self.downsample = downsample

    def forward(self, x: Tensor, mask: Tensor) -> tuple[Tensor, Tensor]:
        """`x (B, C, T)`, `mask (B, 1, T)` float 1 = real frame."""
        h = F.gelu(self.norm(x.transpose(1, 2))).transpose(1, 2) * mask
        x = x + self.drop(self.conv(h)) * mask
        if self.downsample:
            # masked mean of each pair of frames; a step is real when either frame was
            total = F.avg_pool1d(x * mask, 2, ceil_mode=True)
            count = F.avg_pool1d(mask, 2, ceil_mode=True)
            mask = (count > 0).float()
            x = total / count.clamp_min(1e-6) * mask
        return x, mask


class TextMotionEvaluator(nn.Module):
    def __init__(self, config: EvaluatorConfig) -> None:
        super().__init__()
        c = self.config = config
        d = c.feature_dim
        mean = torch.tensor(c.mean, dtype=torch.float32) if c.mean else torch.zeros(d)
        std = torch.tensor(c.std, dtype=torch.float32) if c.std else torch.ones(d)
        if mean.shape != (d,) or std.shape != (d,):
            raise ValueError(f"EvaluatorConfig: mean/std must have {d} entries, got "
                             f"{tuple(mean.shape)} and {tuple(std.shape)}")
        # not persistent: the stats are part of the config, a single source of truth
        self.register_buffer("mean", mean, persistent=False)
        self.register_buffer("std", std.clamp_min(c.std_floor), persistent=False)
        self.inp = nn.Linear(d, c.width)
        self.blocks = nn.ModuleList(
            ConvBlock(c.width, c.kernel, i < c.downsample_blocks, c.dropout)
            for i in range(c.blocks))
        self.motion_out = nn.Sequential(nn.LayerNorm(c.width), nn.Linear(c.width, c.embed_dim))
        self.text_mlp = nn.Sequential(
            nn.Linear(c.text_dim, c.text_hidden), nn.GELU(), nn.Dropout(c.dropout),
            nn.Linear(c.text_hidden, c.embed_dim))

    def set_normalization(self, mean: Tensor, std: Tensor) -> None:
        self.config.mean = [float(v) for v in mean]
        self.config.std = [float(v) for v in std]
        self.mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.std.copy_(torch.as_tensor(std, dtype=torch.float32).clamp_min(self.config.std_floor))

    def save_pretrained(self, directory: str | os.PathLike,
                        extra: dict[str, Any] | None = None) -> Path:
        """Write `model.safetensors`, then `config.json` (the config and `extra`, JSON)."""
        return save_evaluator(self, directory, extra)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def encode_motion(self, feats: Tensor, lengths: Tensor) -> Tensor:
        """`feats (B, T, feature_dim)` raw, zero-padded; `lengths (B,)` -> `(B, embed_dim)`
        unit vectors."""
        if feats.ndim != 3 or feats.shape[-1] != self.config.feature_dim:
            raise ValueError(f"motion features must be (B, T, {self.config.feature_dim}) "
                             f"h3d263 at {self.config.fps:g} fps, got {tuple(feats.shape)}")
        if lengths.shape != (feats.shape[0],):
            raise ValueError(f"lengths must be ({feats.shape[0]},) for {feats.shape[0]} motions, "
                             f"got {tuple(lengths.shape)}")
        if int(lengths.min()) < 1 or int(lengths.max()) > feats.shape[1]:
            raise ValueError(f"lengths must lie in [1, {feats.shape[1]}], got "
                             f"{int(lengths.min())}..{int(lengths.max())}")
        t = torch.arange(feats.shape[1], device=feats.device)
        mask = (t[None, :] < lengths[:, None].to(feats.device)).float()[:, None, :]  # (B,1,T)
        x = (feats - self.mean) / self.std
        x = self.inp(x).transpose(1, 2) * mask  # (B, C, T)
        for block in self.blocks:
            x, mask = block(x, mask)
        pooled = (x * mask).sum(-1) / mask.sum(-1)  # mean over real steps only
        return F.normalize(self.motion_out(pooled), dim=-1)

    def encode_text(self, sentence: Tensor) -> Tensor:
        """`sentence (B, text_dim)` frozen TextEncoder embeddings -> `(B, embed_dim)` unit."""
        if sentence.ndim != 2 or sentence.shape[-1] != self.config.text_dim:
            raise ValueError(f"text embeddings must be (B, {self.config.text_dim}), got "
                             f"{tuple(sentence.shape)}")
        return F.normalize(self.text_mlp(sentence), dim=-1)

    def forward(self, feats: Tensor, lengths: Tensor, sentence: Tensor) -> Tensor:
        """The training loss (scalar) of a batch of pairs."""
        return info_nce(self.encode_motion(feats, lengths), self.encode_text(sentence),
                        self.config.temperature, sentence, self.config.filter_threshold)


def info_nce(motion: Tensor, text: Tensor, temperature: float, sentence: Tensor | None = None,
             threshold: float = 2.0) -> Tensor:
    """Symmetric InfoNCE of paired unit vectors `motion (B, E)`, `text (B, E)`.

    With `sentence (B, S)` (the frozen caption embeddings), off-diagonal pairs whose captions
    have cosine similarity >= `threshold` are masked out of both softmaxes (TMR's filtering)."""
    logits = motion @ text.T / temperature  # (B, B)
    if sentence is not None and threshold <= 1.0:
        s = F.normalize(sentence, dim=-1)
        near = (s @ s.T) >= threshold
        near.fill_diagonal_(False)
        logits = logits.masked_fill(near, float("-inf"))
    target = torch.arange(len(motion), device=motion.device)
    return 0.5 * (F.cross_entropy(logits, target) + F.cross_entropy(logits.T, target))


def save_evaluator(model: TextMotionEvaluator, directory: str | os.PathLike,
                   extra: dict[str, Any] | None = None) -> Path:
    """The evaluator folder (module doc); `extra` adds top-level config.json entries."""
    payload = {"config": asdict(model.config), "num_parameters": model.num_parameters(),
               **(extra or {})}
    return save_pretrained(directory, EVALUATOR_FORMAT, payload, {"model": model})


def load_evaluator(directory: str | os.PathLike) -> tuple[TextMotionEvaluator, dict[str, Any]]:
    """The network (eval mode, CPU) and the whole config.json payload; CheckpointError (or
    MissingCheckpointFile) names the file and what was expected."""
    directory = checkpoint_path(directory)
    payload = read_config(directory, EVALUATOR_FORMAT)
    cfg_path = Path(directory) / CONFIG_NAME
    raw = read_section(payload, "config", [f.name for f in fields(EvaluatorConfig)], cfg_path)
    model = build(cfg_path, lambda: TextMotionEvaluator(EvaluatorConfig(**raw)))
    load_weights(directory, "model", model, EVALUATOR_FORMAT, "the evaluator's weights")
    return model.eval(), payload
