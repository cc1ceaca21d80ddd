"""Inpainting (`msq inpaint`; the paper's Appendix C.2) and re-harmonisation of composed ids.

Temporal modes keep a fraction `keep` (default 0.3) of the source's frames: prefix keeps the
first 30 % and generates the rest, suffix keeps the last 30 %, inbetween the first and the last
15 %. Token k of a scale with n_s tokens covers frames [k W / n_s, (k + 1) W / n_s) of the latent
window (W = downsample x latent steps, clipped to the T real frames), the same physical time on
every scale; a token is FIXED (kept from the source's ids) when its whole span lies in kept
frames, on every scale, and regenerated otherwise.

Spatial modes name the body region to regenerate: `upper` regenerates torso, arms and head and
keeps the pelvis, its trajectory and the legs; `lower` regenerates the legs (with their foot
contacts) and keeps the pelvis, its trajectory and the upper body. The pelvis and the root
trajectory are kept in both modes: every built-in scale contains the pelvis, and new legs under
a kept upper body should walk the same path. The region's feature channels are set to their mean
(0 in the normalised space), the features are quantized, and the tokens of every scale whose
body parts lie only in the kept region are fixed (all their tokens); the other scales
regenerate. With the built-in presets `upper` fixes scale 1 (pelvis) and `lower` fixes scales 1
and 2 (pelvis; pelvis + torso).

What comes back keeps what was given. The sampled tokens alone drift on the kept part (coarse
scales are regenerated under every kept token, and a root integrated through regenerated frames
turns what follows), so the tokens that are not the source's are then fitted through the
decoder (`msq.tasks.token_fit`, `fit_iters` steps): the decoded kept part is pulled to the
source's, pelvis-relative, while the generated part is held near what was sampled (`fit_reg`).
Then, by default, the kept frames / joints are the source's own and the generated part is fitted
to them (`msq.tasks.inpaint_keep`: re-anchored root and heading, seams blended). The meta keeps
the kept-part error of the ids as sampled (`sampled_kept_error_mm`), as fitted
(`tokens_kept_error_mm`), of the tokenizer's own round trip of the source
(`tokenizer_kept_error_mm`: the bar) and the largest step across a seam (`seam_step_mm`,
against `median_step_mm`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor

from msq.metrics import mpjpe
from msq.motion import Motion
from msq.sampling import sample
from msq.scales import body_mask
from msq.skeleton import BODY_PARTS, NUM_JOINTS, UPPER_BODY
from msq.task_configs import INPAINT_FIT_ITERS, INPAINT_FIT_REG, FootFitWeights, check_fit
from msq.tasks.common import (
    TaskError,
    check_bundle,
    check_frames,
    decode_features,
    encode_ids,
    ids_lists,
    motion_features,
    text_condition,
    text_or_empty,
    token_counts,
)
from msq.tasks.foot_fit import foot_fit_loss
from msq.tasks.inpaint_keep import keep_frames, keep_joints, seam_step
from msq.tasks.token_fit import fit_ids, kept_part_loss, reads_features, root_path

if TYPE_CHECKING:
    from msq.transformer_io import Generator

TEMPORAL = ("prefix", "suffix", "inbetween")
SPATIAL = ("upper", "lower")
MODES = TEMPORAL + SPATIAL
DEFAULT_KEEP = 0.3
DEFAULT_BLEND_S = 0.25  # s of generated frames over which a seam's pose offset is blended away


def kept_frames(frames: int, mode: str, keep: float = DEFAULT_KEEP) -> np.ndarray:
    """`(frames,)` bool: the frames a temporal mode keeps (inbetween: keep/2 at each end)."""
    if mode not in TEMPORAL:
        raise TaskError(f"mode={mode!r}: temporal modes are {list(TEMPORAL)}")
    if not 0.0 < keep < 1.0:
        raise TaskError(f"keep={keep}: expected a fraction strictly between 0 and 1")
    mask = np.zeros(frames, dtype=bool)
    if mode == "inbetween":
        k = int(round(keep / 2 * frames))
        mask[:k] = True
        mask[frames - k:] = k > 0
    else:
        k = int(round(keep * frames))
        if mode == "prefix":
            mask[:k] = True
        elif k:
            mask[frames - k:] = True
    return mask


def temporal_fixed_mask(kept: np.ndarray, counts: Sequence[int], downsample: int
                        ) -> list[Tensor]:
    """Per scale `(1, n_s)` bool: True where token k's frame span
    [k W / n_s, (k + 1) W / n_s) (W = downsample * latent steps, clipped to len(kept)) is all
    kept. `counts`: n_s per scale."""
    frames = len(kept)
    window = downsample * -(-frames // downsample)
    out = []
    for n_s in counts:
        fixed = torch.zeros(1, n_s, dtype=torch.bool)
        for k in range(n_s):
            lo = (k * window) // n_s
            hi = min(-(-((k + 1) * window) // n_s), frames)
            fixed[0, k] = lo < hi and bool(kept[lo:hi].all())
        out.append(fixed)
    return out


def spatial_kept_joints(mode: str) -> tuple[int, ...]:
    """The joints a spatial mode keeps (every joint outside the region it regenerates)."""
    if mode not in SPATIAL:
        raise TaskError(f"mode={mode!r}: spatial modes are {list(SPATIAL)}")
    regen = set(UPPER_BODY if mode == "upper" else BODY_PARTS["legs"])
    return tuple(j for j in range(NUM_JOINTS) if j not in regen)


def kept_part(mode: str, frames: int, keep: float | None = None) -> tuple[Any, Any]:
    """(frame index, joint index) of the part `mode` keeps in a motion of `frames` frames."""
    if mode in TEMPORAL:
        return kept_frames(frames, mode, DEFAULT_KEEP if keep is None else keep), slice(None)
    return slice(None), list(spatial_kept_joints(mode))


def spatial_fixed_scales(gen: Generator, mode: str) -> tuple[list[int], tuple[int, ...]]:
    """(0-based scales kept whole, joints kept) for a spatial mode."""
    kept_joints = spatial_kept_joints(mode)
    scales = [s for s, sc in enumerate(gen.tokenizer.preset)
              if set(sc.joints) <= set(kept_joints)]
    return scales, kept_joints


def _check_fixed(fixed: Sequence[Tensor], real: Sequence[Tensor], what: str) -> None:
    n_fixed = sum(int((f & r).sum()) for f, r in zip(fixed, real, strict=True))
    n_real = sum(int(r.sum()) for r in real)
    if n_fixed == 0:
        raise TaskError(f"{what}: the mask keeps no token, so nothing of the source would "
                        "survive; keep more frames or another mode")
    if n_fixed == n_real:
        raise TaskError(f"{what}: the mask keeps every token, so there is nothing to generate; "
                        "keep fewer frames")


def _root_relative(joints: np.ndarray) -> np.ndarray:
    """`(T, J, 3)` -> joints relative to each frame's pelvis; the pelvis row keeps its height
    (x = y = 0), so a wrong pelvis height still counts."""
    out = joints - joints[:, :1]
    out[:, 0, 2] = joints[:, 0, 2]
    return out


def inpaint(gen: Generator, motion: Motion, mode: str, *, text: str | None = None,
            keep: float | None = None, steps: int = 5, temperature: float = 1.0,
            top_k: int | None = None, cfg_scale: float = 1.0, seed: int | None = 0,
            precision: str = "fp32", keep_given: bool = True, blend_s: float = DEFAULT_BLEND_S,
            fit_iters: int = INPAINT_FIT_ITERS, fit_reg: float = INPAINT_FIT_REG,
            fit_feet: bool = False) -> tuple[Motion, float]:
    """Regenerate the part of `motion` (at the tokenizer's fps) that `mode` does not keep.
    `keep_given` (default): the output carries the kept frames / joints of the source as given
    and the generated part fitted to them (`msq.tasks.inpaint_keep`, seams blended over
    `blend_s`); False: the decoded tokens as they are (`meta["tokens_kept_error_mm"]` is their
    kept-part error either way).
    Returns (Motion in the representation's canonical frame, error in mm of the kept part
    against the source's canonical joints: MPJPE over kept frames for temporal modes, over the
    kept joints of all frames for spatial modes, with joints taken relative to their frame's
    pelvis, because a root trajectory integrated through regenerated frames shifts the kept
    frames after them as a whole; `meta["kept_error_global_mm"]` has the unaligned figure).
    `meta["fixed"]` counts fixed tokens per scale. `fit_iters` > 0: the sampled tokens that are
    not the source's are fitted to the kept part (`msq.tasks.token_fit`, `fit_reg` weighing how
    far the generated part may move); `meta["sampled_kept_error_mm"]` is the kept-part error of
    the ids as sampled. `fit_feet`: the same fit also keeps planted feet still and
    the lowest foot on the ground it had over the generated frames (the skate and ground terms
    of `msq.tasks.foot_fit`; not in upper mode, which keeps the legs).
    The fit needs h3d263 (its joint formulas): with another representation the sampled tokens
    are kept as they are (`meta["fit_iters"]` 0)."""
    check_bundle(gen)
    if mode not in MODES:
        raise TaskError(f"mode={mode!r}: expected one of {list(MODES)}")
    try:
        check_fit(fit_iters, fit_reg)
    except ValueError as err:
        raise TaskError(str(err)) from None
    if not isinstance(fit_feet, (bool, np.bool_)):
        raise TaskError(f"fit_feet={fit_feet!r}: expected true or false")
    feats = motion_features(gen, motion)
    frames = check_frames(gen, len(feats), "source length")
    rep = gen.tokenizer.representation
    counts = gen.tokenizer.preset.token_counts(frames)
    if mode in TEMPORAL:
        kept = kept_frames(frames, mode, DEFAULT_KEEP if keep is None else keep)
        src_ids = encode_ids(gen, feats)
        fixed = temporal_fixed_mask(kept, counts, gen.tokenizer.downsample)
    else:
        if keep is not None:
            raise TaskError(f"keep= applies to temporal modes, not mode={mode!r}")
        scales, kept_joints = spatial_fixed_scales(gen, mode)
        blank = feats.copy()
        region = body_mask(rep, "upper" if mode == "upper" else "legs")
        blank[:, region] = gen.tokenizer.feature_mean.cpu().numpy()[region]
        src_ids = encode_ids(gen, blank)
        fixed = [torch.full((1, n), s in scales, dtype=torch.bool) for s, n in enumerate(counts)]
    real = [i >= 0 for i in src_ids]
    _check_fixed(fixed, real, f"inpaint mode={mode}")
    text = text_or_empty(text)
    cond = text_condition(gen, [text])[0] if text is not None else None
    ids = sample(gen.transformer, cond, token_counts(gen, [frames]), steps,
                 temperature=temperature, top_k=top_k, cfg_scale=cfg_scale, seed=seed,
                 fixed_ids=src_ids, fixed_mask=fixed, precision=precision)
    ids = [i.cpu() for i in ids]
    pick = kept_part(mode, frames, keep)
    sampled = decode_features(gen, ids, [frames])[0]
    sampled_joints = rep.decode(sampled.numpy())
    tok = gen.tokenizer
    # the fit reads joints through h3d263's formulas in the tokenizer's raw space
    fits = fit_iters > 0 and reads_features(tok)
    if fits:
        free = torch.zeros(sampled.shape, dtype=torch.bool)
        if mode in TEMPORAL:
            free[torch.from_numpy(~kept)] = True
        else:
            free[:, torch.from_numpy(np.asarray(region))] = True
        rows = torch.from_numpy(pick[0]) if mode in TEMPORAL else pick[0]
        loss = kept_part_loss(feats, rows, pick[1], sampled.to(tok.mean.device),
                              free.to(tok.mean.device), tok.std, float(fit_reg))
        if fit_feet and mode != "upper":   # upper keeps the legs: no foot of its own
            loss = _with_feet(loss, sampled.to(tok.mean.device), tok.fps,
                              ~kept if mode in TEMPORAL else None)
        movable = [(i >= 0) & ~f for i, f in zip(ids, fixed, strict=True)]
        ids = fit_ids(tok, ids, movable, frames, loss, int(fit_iters)).ids
        decoded = rep.decode(decode_features(gen, ids, [frames])[0].numpy())
    else:
        decoded = sampled_joints
    ref = rep.decode(feats)

    def kept_error(joints: np.ndarray) -> tuple[float, float]:
        return (mpjpe(_root_relative(joints)[pick[0]][:, pick[1]],
                      _root_relative(ref)[pick[0]][:, pick[1]]),
                mpjpe(joints[pick[0]][:, pick[1]], ref[pick[0]][:, pick[1]]))

    sampled_err = kept_error(sampled_joints)[0]
    # the bar the kept part is held to: the tokenizer's own round trip of the source
    own = src_ids if mode in TEMPORAL else encode_ids(gen, feats)   # temporal: the same ids
    own_err = kept_error(rep.decode(decode_features(gen, own, [frames])[0].numpy()))[0]
    tokens_err, tokens_global = kept_error(decoded)
    if keep_given and mode in TEMPORAL:
        joints = keep_frames(decoded, ref, kept, int(round(blend_s * gen.tokenizer.fps)))
    elif keep_given:
        joints = keep_joints(decoded, ref, kept_joints)
    else:
        joints = decoded
    err, err_global = kept_error(joints)
    seam = seam_step(joints, kept) if mode in TEMPORAL else (None, None)
    meta = {"task": "inpaint", "mode": mode, "keep": keep, "kept_error_mm": err,
            "kept_error_global_mm": err_global, "keep_given": keep_given,
            "tokens_kept_error_mm": tokens_err, "tokens_kept_error_global_mm": tokens_global,
            "sampled_kept_error_mm": sampled_err, "tokenizer_kept_error_mm": own_err,
            "fit_iters": int(fit_iters) if fits else 0,
            "fit_reg": float(fit_reg), "fit_feet": bool(fit_feet) and fits and mode != "upper",
            "seam_step_mm": seam[0], "median_step_mm": seam[1],
            "fixed": [int(f.sum()) for f in fixed], "steps": steps, "seed": seed,
            "source": str(motion.meta.get("source", "")), "ids": ids_lists(ids)}
    return Motion(joints=joints, fps=gen.tokenizer.fps, text=text or motion.text, meta=meta), err


def _with_feet(loss: Callable[[Tensor], Tensor], sampled: Tensor, fps: float,
               where: np.ndarray | None) -> Callable[[Tensor], Tensor]:
    """`loss` plus the foot fit's skate and ground terms over the frames `where` (`(T,)`
    bool, None = all) (`msq.tasks.foot_fit`; no path or pose term: the kept-part loss holds
    those)."""
    w = FootFitWeights()
    feet = foot_fit_loss(sampled, root_path(sampled), FootFitWeights(0.0, 0.0, w.skate, w.ground),
                         fps, where)
    return lambda raw: loss(raw) + feet(raw)


def kept_part_change(before: Motion, after: Motion, mode: str, keep: float | None = None
                     ) -> float:
    """Mean joint displacement (mm) over the part `mode` keeps between two versions of an
    inpainted motion (e.g. before and after the foot cleanup)."""
    rows, cols = kept_part(mode, before.num_frames, keep)
    return mpjpe(before.joints[rows][:, cols], after.joints[rows][:, cols])


def reharmonise(gen: Generator, ids: Sequence[Tensor], regenerate: Sequence[Tensor], *,
                text: str | None = None, steps: int = 5, temperature: float = 1.0,
                top_k: int | None = None, cfg_scale: float = 1.0, seed: int | None = 0,
                precision: str = "fp32") -> list[Tensor]:
    """Composed ids per scale `(n_s,)` or `(1, n_s)`; `regenerate` per scale bool of the same
    shape (True = re-mask and let the transformer redraw it, with everything else fixed) ->
    new ids per scale `(1, n_s)`. See msq.compose.seam_mask / boundary_mask for the masks."""
    check_bundle(gen)
    ids = [torch.as_tensor(i).reshape(1, -1).long() for i in ids]
    regen = [torch.as_tensor(r).reshape(1, -1).bool() for r in regenerate]
    if len(ids) != len(regen) or any(i.shape != r.shape for i, r in zip(ids, regen,
                                                                        strict=True)):
        raise TaskError("reharmonise: regenerate needs one mask per scale shaped like the ids")
    real = [i >= 0 for i in ids]
    fixed = [r & ~g for r, g in zip(real, regen, strict=True)]
    _check_fixed(fixed, real, "reharmonise")
    text = text_or_empty(text)
    cond = text_condition(gen, [text])[0] if text is not None else None
    counts = torch.stack([r.sum(1) for r in real], 1)
    out = sample(gen.transformer, cond, counts, steps, temperature=temperature, top_k=top_k,
                 cfg_scale=cfg_scale, seed=seed, fixed_ids=[i.clamp_min(0) for i in ids],
                 fixed_mask=fixed, precision=precision)
    return [o.cpu() for o in out]
