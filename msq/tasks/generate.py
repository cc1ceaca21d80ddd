"""Text-to-motion (`msq generate`): texts -> token ids by `msq.sampling.sample` -> Motions."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields, replace
from typing import TYPE_CHECKING

import torch
from torch import Tensor

from msq.motion import Motion
from msq.sampling import sample
from msq.task_configs import check_fit
from msq.tasks.common import (
    FrameHook,
    TaskError,
    as_texts,
    check_bundle,
    check_frames,
    decode_features,
    frame_redraw,
    ids_lists,
    max_frames,
    text_condition,
    to_motion,
    token_counts,
)
from msq.tasks.foot_fit import fit_feet_batch
from msq.tasks.token_fit import reads_features
from msq.transformer import Condition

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


def with_condition(text_cond: Condition, extra: Condition | None) -> Condition:
    """The text condition with every field that `extra` sets (scene tokens, a source motion)
    added; `extra` may not set the text fields, which come from the texts."""
    if extra is None:
        return text_cond
    if not isinstance(extra, Condition):
        raise TaskError(f"condition: expected a msq.transformer.Condition, got "
                        f"{type(extra).__name__}")
    taken = [f.name for f in fields(Condition) if f.name in ("text", "words", "words_mask")
             and getattr(extra, f.name) is not None]
    if taken:
        raise TaskError(f"condition sets {taken}: the text condition comes from the texts; "
                        "pass scene / source fields only")
    batch = text_cond.batch_size
    added = {f.name: getattr(extra, f.name) for f in fields(Condition)
             if getattr(extra, f.name) is not None}
    if extra.batch_size is not None and extra.batch_size != batch:
        raise TaskError(f"condition is for {extra.batch_size} samples, the texts for {batch}")
    return replace(text_cond, **added)


def generate_ids(gen: Generator, texts: str | Sequence[str],
                 lengths: int | Sequence[int] | None = None, *, steps: int = 5,
                 temperature: float = 1.0, top_k: int | None = None, cfg_scale: float = 1.0,
                 seed: int | None = 0, length_mode: str = "mode", precision: str = "fp32",
                 condition: Condition | None = None, redraw=None, redraw_rounds: int = 1
                 ) -> tuple[list[Tensor], list[int]]:
    """Texts -> (ids per scale (B, n_s_max), frames per sample). `condition`: extra condition
    inputs beside the text (scene tokens, ...; `with_condition`); `redraw`: a
    `msq.sampling.RedrawHook`, or a callable of the frame count list returning one (how
    `generate` passes a frame-level hook once the lengths are known)."""
    check_bundle(gen)
    items = as_texts(texts)
    cond, sentence = text_condition(gen, items)
    cond = with_condition(cond, condition)
    frames = resolve_lengths(gen, len(items), lengths, sentence, length_mode, seed)
    counts = token_counts(gen, frames)
    if callable(getattr(redraw, "for_frames", None)):
        redraw = redraw.for_frames(counts, frames)
    ids = sample(gen.transformer, cond, counts, steps,
                 temperature=temperature, top_k=top_k, cfg_scale=cfg_scale, seed=seed,
                 precision=precision, redraw=redraw, redraw_rounds=redraw_rounds)
    return [i.cpu() for i in ids], frames


class _FrameRedraw:
    """Defers building the token-level redraw hook until the frame counts are known."""

    def __init__(self, gen: Generator, hook: FrameHook, texts: list[str]) -> None:
        self.gen, self.hook, self.texts = gen, hook, texts

    def for_frames(self, counts: Tensor, frames: list[int]):
        def decode(ids: list[Tensor]) -> list[Motion]:
            feats = decode_features(self.gen, ids, frames)
            return [to_motion(self.gen, f, t, {}) for f, t in zip(feats, self.texts,
                                                                  strict=True)]

        return frame_redraw(self.hook, decode, counts, frames)


def generate(gen: Generator, texts: str | Sequence[str],
             lengths: int | Sequence[int] | None = None, *, steps: int = 5,
             temperature: float = 1.0, top_k: int | None = None, cfg_scale: float = 1.0,
             seed: int | None = 0, length_mode: str = "mode", precision: str = "fp32",
             condition: Condition | None = None, redraw_frames: FrameHook | None = None,
             redraw_rounds: int = 1, foot_fit_iters: int = 0) -> list[Motion]:
    """Texts (one or a list) -> one Motion per text at the tokenizer's frame rate (20 fps for
    h3d263), in the representation's canonical frame (h3d263: starts at the origin, facing +y).

    lengths: frames per text (an int for all); None = the bundle's length estimator
    (`length_mode` "mode" or "sample"). precision: "fp32" | "bf16" (msq.sampling.sample).
    Each motion's ids per scale are in `meta["ids"]`. `condition`: extra condition inputs
    (`with_condition`); `redraw_frames`: a `msq.tasks.common.FrameHook` that may flag frames
    of the finished motions to draw again (`redraw_rounds` times at most). `foot_fit_iters`:
    steps of the foot fit (`msq.tasks.foot_fit`: planted feet still, the sampled path
    kept; 0 = the tokens as sampled; a joints66 or root-relative tokenizer keeps them as sampled,
    `meta["foot_fit"]` None), its figures in `meta["foot_fit"]`.
    """
    try:
        check_fit(foot_fit_iters, name="foot_fit_iters")
    except ValueError as err:
        raise TaskError(str(err)) from None
    items = as_texts(texts)
    redraw = _FrameRedraw(gen, redraw_frames, items) if redraw_frames is not None else None
    ids, frames = generate_ids(gen, items, lengths, steps=steps, temperature=temperature,
                               top_k=top_k, cfg_scale=cfg_scale, seed=seed,
                               length_mode=length_mode, precision=precision,
                               condition=condition, redraw=redraw,
                               redraw_rounds=redraw_rounds)
    fitted = None
    if foot_fit_iters and reads_features(gen.tokenizer):
        ids, fitted = fit_feet_batch(gen.tokenizer, ids, frames, iters=int(foot_fit_iters))
    feats = decode_features(gen, ids, frames)
    meta = {"task": "generate", "steps": steps, "temperature": temperature, "top_k": top_k,
            "cfg_scale": cfg_scale, "seed": seed, "precision": precision}
    return [to_motion(gen, f, t, dict(meta, frames=n, ids=ids_lists(ids, b),
                                      foot_fit=None if fitted is None else
                                      fitted[b].meta(int(foot_fit_iters))))
            for b, (f, t, n) in enumerate(zip(feats, items, frames, strict=True))]
