"""Text-to-motion (`msq generate`): texts -> token ids by `msq.sampling.sample` -> Motions."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import torch
from torch import Tensor

from msq.motion import Motion
from msq.sampling import sample
from msq.tasks.common import (
    TaskError,
    as_texts,
    check_bundle,
    check_frames,
    decode_features,
    ids_lists,
    max_frames,
    text_condition,
    to_motion,
    token_counts,
)

if TYPE_CHECKING:
    from msq.transformer_io import Generator


def predict_lengths(gen: Generator, sentence: Tensor, mode: str = "mode",
                    seed: int | None = 0) -> list[int]:
    """Frames per text from the bundle's length estimator, clipped to what the model supports.
    `sentence` (B, Dt) sentence embeddings."""
    if gen.length is None:
        raise TaskError("no length given and the bundle has no length estimator: pass "
                        "length=FRAMES (lengths=[...] in Python)")
    rng = None
    if mode == "sample":
        rng = torch.Generator()
        rng.manual_seed(0 if seed is None else seed)
    frames = gen.length.predict(sentence, mode=mode, generator=rng)
    lo, hi = gen.tokenizer.downsample, max_frames(gen)
    return [min(max(int(f), lo), hi) for f in torch.as_tensor(frames).reshape(-1).tolist()]


def resolve_lengths(gen: Generator, n: int, lengths: int | Sequence[int] | None,
                    sentence: Tensor, mode: str = "mode", seed: int | None = 0) -> list[int]:
    if lengths is None:
        return predict_lengths(gen, sentence, mode, seed)
    frames = [int(lengths)] * n if isinstance(lengths, int) else [int(x) for x in lengths]
    if len(frames) != n:
        raise TaskError(f"{len(frames)} lengths for {n} texts: give one length per text")
    return [check_frames(gen, f) for f in frames]


def generate_ids(gen: Generator, texts: str | Sequence[str],
                 lengths: int | Sequence[int] | None = None, *, steps: int = 5,
                 temperature: float = 1.0, top_k: int | None = None, cfg_scale: float = 1.0,
                 seed: int | None = 0, length_mode: str = "mode", precision: str = "fp32"
                 ) -> tuple[list[Tensor], list[int]]:
    """Texts -> (ids per scale (B, n_s_max), frames per sample)."""
    check_bundle(gen)
    items = as_texts(texts)
    cond, sentence = text_condition(gen, items)
    frames = resolve_lengths(gen, len(items), lengths, sentence, length_mode, seed)
    ids = sample(gen.transformer, cond, token_counts(gen, frames), steps,
                 temperature=temperature, top_k=top_k, cfg_scale=cfg_scale, seed=seed,
                 precision=precision)
    return [i.cpu() for i in ids], frames


def generate(gen: Generator, texts: str | Sequence[str],
             lengths: int | Sequence[int] | None = None, *, steps: int = 5,
             temperature: float = 1.0, top_k: int | None = None, cfg_scale: float = 1.0,
             seed: int | None = 0, length_mode: str = "mode", precision: str = "fp32"
             ) -> list[Motion]:
    """Texts (one or a list) -> one Motion per text at the tokenizer's frame rate (20 fps for
    h3d263), in the representation's canonical frame (h3d263: starts at the origin, facing +y).

    lengths: frames per text (an int for all); None = the bundle's length estimator
    (`length_mode` "mode" or "sample"). precision: "fp32" | "bf16" (msq.sampling.sample).
    Each motion's ids per scale are in `meta["ids"]`.
    """
    items = as_texts(texts)
    ids, frames = generate_ids(gen, items, lengths, steps=steps, temperature=temperature,
                               top_k=top_k, cfg_scale=cfg_scale, seed=seed,
                               length_mode=length_mode, precision=precision)
    feats = decode_features(gen, ids, frames)
    meta = {"task": "generate", "steps": steps, "temperature": temperature, "top_k": top_k,
            "cfg_scale": cfg_scale, "seed": seed, "precision": precision}
    return [to_motion(gen, f, t, dict(meta, frames=n, ids=ids_lists(ids, b)))
            for b, (f, t, n) in enumerate(zip(feats, items, frames, strict=True))]
