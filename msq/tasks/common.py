"""Shared pieces of the generation tasks: errors, the text condition, frame <-> token counts,
encoding a motion to ids and decoding ids back to a `Motion`.

Conventions: frames are tokenizer frames (features frames at `tokenizer.fps`, 20 for h3d263);
ids are per scale `(B, n_s_max)` LongTensors padded with -1, as `MSQTokenizer.encode` and
`msq.sampling.sample` give them.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import torch
from torch import Tensor

from msq.motion import Motion
from msq.transformer import Condition

if TYPE_CHECKING:
    from msq.text import TextEncoder
    from msq.transformer_io import Generator


class TaskError(ValueError):
    """Input a generation task cannot take (empty text, bad length, bad mask, wrong bundle)."""


class FrameHook(Protocol):
    """The tasks' side of the sampler's redraw seat: sees the finished motions of a batch (as
    the task would return them) and the round, returns per motion a bool `(T,)` of frames to
    draw again (None or all False: keep it), or None to accept every motion."""

    def __call__(self, motions: list[Motion], round: int) -> list[np.ndarray | None] | None: ...


@lru_cache(maxsize=2)
def text_encoder(path: str | None) -> TextEncoder:
    """One `msq.text.TextEncoder` per folder (None = the MiniLM default), kept for reuse."""
    from msq.text import TextEncoder

    return TextEncoder(path)


def as_texts(texts: str | Sequence[str]) -> list[str]:
    items = [texts] if isinstance(texts, str) else list(texts)
    if not items:
        raise TaskError("texts: expected at least one text")
    for i, t in enumerate(items):
        if not isinstance(t, str) or not t.strip():
            raise TaskError(f"text {i} is empty: a description of the motion is required")
    return items


def text_condition(gen: Generator, texts: Sequence[str]) -> tuple[Condition, Tensor]:
    """Texts -> (Condition with sentence + word embeddings, sentence embeddings (B, Dt))."""
    enc = text_encoder(None if gen.text_model is None else str(gen.text_model))
    want = gen.transformer.config.text_dim
    if enc.dim != want:
        raise TaskError(f"text encoder {enc.path} gives {enc.dim}-d embeddings; the transformer "
                        f"was built for text_dim={want}")
    encoded = enc.encode(list(texts))
    dev = device(gen)
    cond = Condition.from_text(tuple(t.to(dev) for t in encoded))  # type: ignore[arg-type]
    return cond, encoded[0]


def device(gen: Generator) -> torch.device:
    return next(gen.transformer.parameters()).device


def max_frames(gen: Generator) -> int:
    """Longest window the bundle supports: transformer max_steps x downsample (or the bundle's
    meta "max_frames" when smaller)."""
    limit = gen.transformer.config.max_steps * gen.tokenizer.downsample
    meta = gen.meta.get("max_frames")
    return min(limit, int(meta)) if meta else limit


def check_frames(gen: Generator, frames: int, where: str = "length") -> int:
    frames = int(frames)
    lo, hi = gen.tokenizer.downsample, max_frames(gen)
    if not lo <= frames <= hi:
        raise TaskError(f"{where}={frames} frames: the model supports {lo}..{hi} frames "
                        f"({hi / gen.tokenizer.fps:g} s at {gen.tokenizer.fps:g} fps)")
    return frames


def token_counts(gen: Generator, frames: Sequence[int]) -> Tensor:
    """Frames per sample -> `(B, S)` token counts (the preset's one definition)."""
    return torch.tensor([gen.tokenizer.preset.token_counts(int(f)) for f in frames],
                        dtype=torch.long)


def check_bundle(gen: Generator) -> None:
    sizes, tok = gen.transformer.codebook_sizes, gen.tokenizer.codebook_sizes
    if list(sizes) != list(tok):
        raise TaskError(f"the transformer's codebook sizes {sizes} differ from the tokenizer's "
                        f"{tok}: not one bundle")


def motion_features(gen: Generator, motion: Motion, where: str = "source") -> np.ndarray:
    """A `Motion` at the tokenizer's rate -> raw features `(T, D)`. A motion at another rate
    is an error (resampling is explicit: `Motion.resample`)."""
    fps = gen.tokenizer.fps
    if abs(motion.fps - fps) > 1e-6:
        raise TaskError(f"{where} is at {motion.fps:g} fps; the model expects {fps:g} fps "
                        f"(resample it first: Motion.resample({fps:g}))")
    return gen.tokenizer.representation.encode(motion.joints)


def encode_ids(gen: Generator, feats: np.ndarray | Tensor) -> list[Tensor]:
    """Raw features `(T, D)` -> ids per scale `(1, n_s)`."""
    ids = gen.tokenizer.encode(torch.as_tensor(np.asarray(feats))[None])
    return [i.cpu() for i in ids]


def decode_features(gen: Generator, ids: Sequence[Tensor], frames: Sequence[int]) -> list[Tensor]:
    """Ids per scale `(B, n_s_max)` -> raw features per sample `(T_b, D)`."""
    feats = gen.tokenizer.decode([i.to(gen.tokenizer.mean.device) for i in ids],
                                 lengths=list(frames))
    return [feats[b, : int(f)].cpu() for b, f in enumerate(frames)]


def to_motion(gen: Generator, feats: Tensor | np.ndarray, text: str, meta: dict[str, Any]
              ) -> Motion:
    joints = gen.tokenizer.representation.decode(np.asarray(feats))
    return Motion(joints=joints, fps=gen.tokenizer.fps, text=text, meta=meta)


def text_or_empty(text: str | None) -> str | None:
    if text is None:
        return None
    if not text.strip():
        raise TaskError("text is empty: give a description or leave text out")
    return text


def path_str(path: str | os.PathLike | None) -> str | None:
    return None if path is None else str(path)


def ids_lists(ids: Sequence[Tensor], b: int = 0) -> list[list[int]]:
    """Sample b's real ids per scale as JSON-friendly lists (for `Motion.meta["ids"]`)."""
    return [i[b][i[b] >= 0].tolist() for i in ids]


def frames_to_tokens(frame_mask: np.ndarray, counts: Sequence[int], frames: int,
                     margin: int = 1) -> list[np.ndarray]:
    """Bool frames `(T,)` -> per scale bool `(n_s,)`: the tokens whose span of the window
    overlaps a flagged frame, grown by `margin` tokens each side. Token k of n_s covers frames
    [k T / n_s, (k + 1) T / n_s) (the layout of `msq.transformer`: equal spans per scale)."""
    flagged = np.flatnonzero(np.asarray(frame_mask, bool)[:frames])
    out = []
    for n in counts:
        mask = np.zeros(int(n), dtype=bool)
        if len(flagged):
            k = np.unique(np.minimum((flagged * int(n)) // frames, int(n) - 1))
            for d in range(-margin, margin + 1):
                mask[np.clip(k + d, 0, int(n) - 1)] = True
        out.append(mask)
    return out


def frame_redraw(hook: FrameHook, decode: Callable[[list[Tensor]], list[Motion]],
                 counts: Tensor, frames: int | Sequence[int], keep_scales: Sequence[int] = ()
                 ) -> Callable[[list[Tensor], int], list[Tensor] | None]:
    """A `msq.sampling.RedrawHook` from a frame-level `hook`: decode the ids with the task's
    `decode`, ask the hook, turn its frames into tokens (`frames_to_tokens`) of every scale but
    `keep_scales` (e.g. a trajectory's fixed pelvis scale). `counts` `(B, S)` token counts,
    `frames` the window length of every sample (or one per sample)."""
    per = [int(frames)] * len(counts) if isinstance(frames, int) else [int(f) for f in frames]

    def redraw(ids: list[Tensor], round_: int) -> list[Tensor] | None:
        asked = hook(decode(ids), round_)
        if asked is None:
            return None
        masks = [torch.zeros_like(i, dtype=torch.bool) for i in ids]
        for b, frame_mask in enumerate(asked):
            if frame_mask is None or not np.asarray(frame_mask).any():
                continue
            for s, m in enumerate(frames_to_tokens(frame_mask, counts[b].tolist(), per[b])):
                if s not in keep_scales:
                    masks[s][b, : len(m)] = torch.from_numpy(m)
        return masks if any(bool(m.any()) for m in masks) else None

    return redraw
