"""Text-based editing (`msq edit`): the source motion's ids are the `Condition.source` tokens,
and the edited motion's ids are predicted in a single iteration (K = 1), as the paper does, by
a bundle trained for editing (`meta["task"] == "edit"`, `source_motion: true`). The edited
motion has the source's length.

Two training-free variants keep more of the source (measured in the README, "Editing"):
`remask` < 1 starts from the source's own ids and redraws only that fraction of them (chosen at
random with the seed, the rest fixed); `residual=true` returns the source plus what the edit
changed, `source + decode(edited ids) - decode(source ids)`, so the tokenizer's own
reconstruction error of the unchanged part does not reach the output."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

from msq.motion import Motion
from msq.sampling import sample
from msq.tasks.common import (
    TaskError,
    as_texts,
    check_bundle,
    check_frames,
    decode_features,
    device,
    encode_ids,
    ids_lists,
    motion_features,
    text_condition,
    to_motion,
    token_counts,
)

if TYPE_CHECKING:
    from msq.transformer_io import Generator


def check_edit_bundle(gen: Generator) -> None:
    task = gen.meta.get("task")
    if task != "edit" or not gen.transformer.config.source_motion:
        raise TaskError(f"this bundle was trained for task {task!r} (source_motion="
                        f"{gen.transformer.config.source_motion}); editing needs one trained "
                        "with task 'edit' and source_motion: true")


def source_motion(motion: Motion, fps: float) -> Motion:
    """The source at `fps`: resampled when it carries another rate (a Motion always stores
    one; a file without a rate is refused by the readers, naming `fps=`)."""
    return motion if abs(motion.fps - fps) < 1e-6 else motion.resample(fps)


def edit(gen: Generator, motion: Motion, text: str, *, steps: int = 1, temperature: float = 1.0,
         top_k: int | None = None, cfg_scale: float = 1.0, seed: int | None = 0,
         precision: str = "fp32", remask: float = 1.0, residual: bool = False) -> Motion:
    """Edit `motion` as `text` says. `steps` stays 1 (the paper's single iteration) unless a
    caller asks otherwise; `remask` and `residual`: the module docstring."""
    check_bundle(gen)
    check_edit_bundle(gen)
    if not 0.0 < remask <= 1.0:
        raise TaskError(f"remask={remask:g}: expected the fraction of the source's tokens to "
                        "redraw, in (0, 1] (1 = predict every token)")
    (text,) = as_texts([text])
    src = source_motion(motion, gen.tokenizer.fps)
    feats = motion_features(gen, src)
    frames = check_frames(gen, len(feats), "source length")
    src_ids = encode_ids(gen, feats)
    cond, _ = text_condition(gen, [text])
    cond.source = [i.to(device(gen)) for i in src_ids]
    fixed = None
    if remask < 1.0:
        g = torch.Generator().manual_seed(0 if seed is None else int(seed))
        fixed = [(torch.rand(i.shape, generator=g) >= remask) & (i >= 0) for i in src_ids]
    ids = sample(gen.transformer, cond, token_counts(gen, [frames]), steps,
                 temperature=temperature, top_k=top_k, cfg_scale=cfg_scale, seed=seed,
                 precision=precision, fixed_ids=src_ids if fixed else None, fixed_mask=fixed)
    ids = [i.cpu() for i in ids]
    meta = {"task": "edit", "steps": steps, "seed": seed, "resampled_from_fps": motion.fps
            if src is not motion else None, "source_ids": ids_lists(src_ids),
            "ids": ids_lists(ids), "remask": remask, "residual": residual}
    out = to_motion(gen, decode_features(gen, ids, [frames])[0], text, meta)
    if residual:
        rep = gen.tokenizer.representation
        rec = rep.decode(decode_features(gen, src_ids, [frames])[0].numpy())
        out = out.copy(joints=(rep.decode(feats) + out.joints - rec).astype(np.float32))
    return out
