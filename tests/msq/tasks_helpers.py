"""Shared builders for the generation-task tests: the real h3d263 tokenizer
(checkpoints/msq-h3d263), a tiny random MaskedTransformer on its codebooks, and a generated
walk at 20 fps. The random transformer checks the plumbing (fixed tokens, lengths, errors),
not the quality of what it generates."""

from __future__ import annotations

import torch

from msq.length import LengthConfig, LengthEstimator
from msq.motion import Motion
from msq.tokenizer import MSQTokenizer
from msq.transformer import MaskedTransformer, TransformerConfig
from msq.transformer_io import Generator
from msq_hsi.paths import CHECKOUT
from tests.msq.test_tokenizer import walk

TOKENIZER = CHECKOUT / "checkpoints" / "msq-h3d263"
MAX_STEPS = 24   # 96 frames at 4x: the tiny model's longest window


def tiny_generator(task: str = "t2m", length: bool = False, seed: int = 0) -> Generator:
    torch.manual_seed(seed)
    tok = MSQTokenizer.from_pretrained(TOKENIZER)
    cfg = TransformerConfig(codebook_sizes=tok.codebook_sizes, width=32, depth=1, heads=2,
                            ff_mult=2, dropout=0.0, max_steps=MAX_STEPS,
                            source_motion=task == "edit")
    est = None
    if length:
        est = LengthEstimator(LengthConfig(hidden=16, max_steps=MAX_STEPS, min_frames=8,
                                           max_frames=4 * MAX_STEPS, dropout=0.0)).eval()
    return Generator(MaskedTransformer(cfg).eval(), tok, est, None,
                     {"task": task, "fps": tok.fps})


def walk_motion(frames: int = 61, fps: float = 20.0) -> Motion:
    """A walk of `frames` joint frames (h3d263 gives frames - 1 feature frames)."""
    return Motion(walk(frames, fps=fps), fps, text="a person walks")
