"""Iterative masked decoding (MaskGIT / MoMask style) with a fixed-token mask.

    ids = [MASK] on every free real position, the fixed ids elsewhere, -1 on padding
    for k = 1 .. K:
        logits = model(ids)                      # CFG: uncond + w (cond - uncond), one 2B pass
        sample a code at every masked position   # temperature, top-k, seeded generator
        confidence = its probability (before temperature); decided and fixed tokens: +inf
        re-mask the ceil(gamma(k / K) n) least confident, n = free real tokens of the sample

gamma(1) = 0, so after the K-th iteration nothing is masked. Fixed tokens are never masked,
never re-predicted and copied into the output unchanged: that one mechanism serves composition,
trajectory control, inpainting and editing. The count n is per sample and counts only real
(non-padding), non-fixed positions, over all scales together (as in training).

The redraw seat (`redraw=`): after the K iterations the finished ids go to a caller's
`RedrawHook`, which may name tokens to draw again (per scale, a bool mask); those are masked and
K more iterations run with every other token held fixed, up to `redraw_rounds` times or until
the hook names none. The hook knows nothing of this module's internals and this module nothing
of what the hook checks (hsi's `resample` hook decodes the ids and flags the frames where the
body collides with the scene; msq itself stays scene-agnostic).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import torch
from torch import Tensor

from msq.masking import PAD, cosine_schedule
from msq.transformer import COND_TYPES, Condition, MaskedTransformer


class RedrawHook(Protocol):
    """Called with the finished ids (per scale `(B, n_s_max)`, -1 padded) and the round (0 after
    the first K iterations); returns per scale `(B, n_s_max)` bool masks of tokens to draw again,
    or None to accept the ids as they are."""

    def __call__(self, ids: list[Tensor], round: int) -> list[Tensor] | None: ...


def counts_tensor(lengths: Tensor | Sequence[int] | Sequence[Sequence[int]], num_scales: int,
                  batch: int | None) -> Tensor:
    """Token counts per scale -> (B, S) LongTensor. A flat list (one window for every sample,
    e.g. `ScalePreset.token_counts(frames)`) is repeated `batch` times (1 when None)."""
    t = torch.as_tensor(lengths, dtype=torch.long)
    if t.dim() == 1:
        t = t[None].expand(batch or 1, -1)
    if t.dim() != 2 or t.shape[1] != num_scales:
        raise ValueError(f"lengths must give {num_scales} token counts per sample, got "
                         f"shape {tuple(t.shape)}")
    if batch is not None and t.shape[0] != batch:
        raise ValueError(f"lengths are for {t.shape[0]} samples, the condition for {batch}")
    if bool((t < 1).any()):
        raise ValueError("every scale needs at least one token")
    return t.contiguous()


@dataclass(frozen=True)
class Speedups:
    """The sampler's exact speed-ups, each switchable so tools/bench_sampling.py can measure it
    and tests can check that it changes no id. All on by default.

    cache_condition: encode the condition once per run, not once per iteration;
    batch_guidance: the conditional and unconditional passes of CFG as one forward of 2B;
    inference_mode: run under torch.inference_mode (off = autograd records every op);
    masked_rows_only: softmax / top-k / Gumbel only at still-masked positions (the others are
    never read); the noise is still drawn for every position so the random stream is unchanged.
    """

    cache_condition: bool = True
    batch_guidance: bool = True
    inference_mode: bool = True
    masked_rows_only: bool = True


NO_SPEEDUPS = Speedups(False, False, False, False)

# "bf16" runs the transformer under bfloat16 autocast: on CPUs with AVX512-BF16 or AMX (and on
# GPUs) faster for batches (batch 32 with guidance on a 2-core AMD EPYC: 1.4x on 2 threads, 1.5x
# on 1; batch 1: 1.3x on 1 thread, slower on 2; tools/bench_sampling.py). Not exact (logits
# move by bf16 rounding, so some draws differ), which is why it is a precision choice and not
# one of the exact `Speedups`
PRECISIONS = ("fp32", "bf16")


def precision_context(precision: str, device: torch.device) -> contextlib.AbstractContextManager:
    """The autocast context for a sampling `precision` ("fp32" | "bf16")."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {list(PRECISIONS)}, got {precision!r}")
    if precision == "fp32":
        return contextlib.nullcontext()
    return torch.autocast(device.type, dtype=torch.bfloat16)


def _filter_top_k(logits: Tensor, top_k: int | None) -> Tensor:
    if top_k is None or top_k <= 0 or top_k >= logits.shape[-1]:
        return logits
    kth = logits.topk(top_k, dim=-1).values[..., -1:]
    return logits.masked_fill(logits < kth, float("-inf"))


def _draw(logits: Tensor, temperature: float, generator: torch.Generator,
          rows: Tensor | None = None) -> Tensor:
    """(B, n, K) logits -> (B, n) sampled ids (Gumbel-max with the seeded generator). `rows`
    (B, n) bool: only there are ids drawn (others are 0), from the same noise as without it."""
    if temperature <= 0:
        return logits.argmax(-1)
    u = torch.rand(logits.shape, generator=generator, device=logits.device)
    if rows is not None:
        out = torch.zeros(logits.shape[:-1], dtype=torch.long, device=logits.device)
        out[rows] = _draw_from(logits[rows], temperature, u[rows])
        return out
    return _draw_from(logits, temperature, u)


def _draw_from(logits: Tensor, temperature: float, u: Tensor) -> Tensor:
    gumbel = -torch.log((-torch.log(u.clamp(1e-20, 1.0))).clamp(min=1e-20))
    return (logits / temperature + gumbel).argmax(-1)


def sample(model: MaskedTransformer, cond: Condition | None,
           lengths: Tensor | Sequence[int] | Sequence[Sequence[int]], steps: int = 5, *,
           temperature: float = 1.0, top_k: int | None = None, cfg_scale: float = 1.0,
           seed: int | None = 0, fixed_ids: Sequence[Tensor] | None = None,
           fixed_mask: Sequence[Tensor] | None = None, speedups: Speedups | None = None,
           precision: str = "fp32", redraw: RedrawHook | None = None,
           redraw_rounds: int = 1) -> list[Tensor]:
    """Generate ids per scale: list of (B, n_s_max) LongTensor, -1 beyond each sample's counts.

    cond: the condition (None = unconditional); lengths: token counts per scale, flat (S,) or
    (B, S); steps: K iterations (>= 1); temperature: >= 0, 0 = greedy (the most likely code
    at every position), 1 = the model's distribution; cfg_scale w: logits = uncond +
    w (cond - uncond) (1 = no guidance, no extra pass); seed: makes the run reproducible
    (None = nondeterministic);
    fixed_ids/fixed_mask: per scale (B, n_s_max) ids and bool mask of tokens no iteration may
    change (fixed positions beyond a sample's counts are ignored). speedups: see `Speedups`
    (None = all on); they change the speed only, never the ids. precision: "fp32" or "bf16"
    (bfloat16 autocast of the transformer; faster where the hardware has bf16 units, not exact).
    redraw / redraw_rounds: the redraw seat of the module docstring (fixed tokens are never
    redrawn, whatever the hook asks).
    """
    if redraw_rounds < 0:
        raise ValueError(f"redraw_rounds must be >= 0, got {redraw_rounds}")
    if not temperature >= 0:  # NaN too
        raise ValueError(f"temperature must be >= 0 (0 = greedy), got {temperature}")
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    sp = speedups or Speedups()
    ctx = torch.inference_mode() if sp.inference_mode else contextlib.nullcontext()
    cast = precision_context(precision, next(model.parameters()).device)
    was_training = model.training
    model.eval()
    try:
        with ctx, cast:
            return _sample(model, cond, lengths, steps, temperature, top_k, cfg_scale, seed,
                           fixed_ids, fixed_mask, sp, redraw, redraw_rounds)
    finally:
        model.train(was_training)


def _sample(model: MaskedTransformer, cond: Condition | None,
            lengths: Tensor | Sequence[int] | Sequence[Sequence[int]], steps: int,
            temperature: float, top_k: int | None, cfg_scale: float, seed: int | None,
            fixed_ids: Sequence[Tensor] | None, fixed_mask: Sequence[Tensor] | None,
            sp: Speedups, redraw: RedrawHook | None = None, redraw_rounds: int = 1
            ) -> list[Tensor]:
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    dev = next(model.parameters()).device
    counts = counts_tensor(lengths, model.num_scales, cond.batch_size if cond else None).to(dev)
    batch, widths = counts.shape[0], counts.max(0).values.tolist()
    gen = torch.Generator(device=dev)
    if seed is None:
        gen.seed()  # a fresh nondeterministic seed, without touching the global RNG
    else:
        gen.manual_seed(seed)

    real = [torch.arange(w, device=dev) < counts[:, s, None] for s, w in enumerate(widths)]
    fixed = [torch.zeros(batch, w, dtype=torch.bool, device=dev) for w in widths]
    ids = [torch.where(r, torch.full_like(r, k, dtype=torch.long), torch.full_like(r, PAD,
           dtype=torch.long)) for r, k in zip(real, model.mask_ids, strict=True)]
    if fixed_mask is not None:
        if fixed_ids is None or len(fixed_mask) != model.num_scales:
            raise ValueError("fixed_mask needs fixed_ids and one mask per scale")
        for s in range(model.num_scales):
            fm = fixed_mask[s].to(dev).bool()[:, : widths[s]]
            fixed[s][:, : fm.shape[1]] = fm & real[s][:, : fm.shape[1]]
            fi = fixed_ids[s].to(dev).long()[:, : widths[s]]
            sub = fixed[s][:, : fi.shape[1]]
            if bool(((fi < 0) | (fi >= model.codebook_sizes[s]))[sub].any()):
                raise ValueError(f"scale {s}: fixed ids must lie in [0, K_s)")
            ids[s][:, : fi.shape[1]] = torch.where(sub, fi, ids[s][:, : fi.shape[1]])

    guided = cond is not None and cfg_scale != 1.0
    encoded = _ConditionTokens(model, cond, batch, guided, sp) if sp.cache_condition else None

    flat_real = torch.cat(real, 1)
    flat_fixed = torch.cat(fixed, 1)
    mask_id = torch.cat([torch.full((w,), m, device=dev) for w, m in
                         zip(widths, model.mask_ids, strict=True)])

    def decode(ids: list[Tensor], masked: Tensor) -> list[Tensor]:
        """K iterations from `ids` with `masked` (B, N) the positions still to draw."""
        n_free = masked.sum(1)                                                 # (B,)
        for k in range(1, steps + 1):
            if not bool(masked.any()):  # everything fixed or decided: nothing left to predict
                break
            enc = encoded or _ConditionTokens(model, cond, batch, guided, sp)
            logits = enc.logits(ids, counts, cfg_scale)
            confs, preds = [], []
            for lg, rows in zip(logits, masked.split(widths, 1), strict=True):
                preds.append(pred := _predict(lg, rows if sp.masked_rows_only else None, top_k,
                                              temperature, gen))
                confs.append(_confidence(lg, pred, rows if sp.masked_rows_only else None))
            pred = torch.cat(preds, 1)
            conf = torch.cat(confs, 1).masked_fill(~masked, math.inf)         # only masked compete
            flat_ids = torch.where(masked, pred, torch.cat(ids, 1))
            n_mask = torch.ceil(cosine_schedule(k / steps) * n_free.double()).long()
            ranks = conf.argsort(dim=1, stable=True).argsort(dim=1)
            masked = (ranks < n_mask[:, None]) & masked
            flat_ids = torch.where(masked, mask_id.expand_as(flat_ids), flat_ids)
            ids = list(flat_ids.split(widths, 1))
        return [torch.where(r, t, torch.full_like(t, PAD)) for t, r in zip(ids, real, strict=True)]

    ids = decode(ids, flat_real & ~flat_fixed)
    for round_ in range(redraw_rounds if redraw is not None else 0):
        asked = redraw([t.clone() for t in ids], round_)
        if asked is None:
            break
        if len(asked) != model.num_scales:
            raise ValueError(f"redraw hook returned {len(asked)} masks for "
                             f"{model.num_scales} scales")
        again = torch.cat([a.to(dev).bool()[:, :w] for a, w in zip(asked, widths, strict=True)],
                          1) & flat_real & ~flat_fixed
        if not bool(again.any()):
            break
        flat = torch.where(again, mask_id.expand(batch, -1), torch.cat(ids, 1))
        ids = decode(list(flat.split(widths, 1)), again)
    return ids


def _predict(lg: Tensor, rows: Tensor | None, top_k: int | None, temperature: float,
             gen: torch.Generator) -> Tensor:
    """(B, n, K) logits -> (B, n) drawn ids; with `rows`, only those rows are computed."""
    return _draw(_filter_top_k(lg.float(), top_k), temperature, gen, rows)


def _confidence(lg: Tensor, pred: Tensor, rows: Tensor | None) -> Tensor:
    """Probability (before temperature and top-k) of each drawn id, (B, n); 0 off `rows`."""
    if rows is None:
        return lg.float().softmax(-1).gather(-1, pred[..., None])[..., 0]
    out = torch.zeros(pred.shape, dtype=torch.float32, device=pred.device)
    out[rows] = lg[rows].float().softmax(-1).gather(-1, pred[rows][:, None])[:, 0]
    return out


class _ConditionTokens:
    """The encoded condition of one run and the forward pass(es) that use it."""

    def __init__(self, model: MaskedTransformer, cond: Condition | None, batch: int,
                 guided: bool, sp: Speedups) -> None:
        self.model, self.guided, self.batched = model, guided, sp.batch_guidance
        ctoks, cmask, types = model.encode_condition_typed(cond, batch)
        self.cond = ctoks, cmask
        # the reference pass: every condition token dropped but the null one, as in training's
        # condition dropout, or (`cond.guide_keep`) all but the kept types, so the guidance
        # amplifies the other condition alone (trained by dropping each condition separately)
        keep = tuple(cond.guide_keep) if cond is not None else ()
        if set(keep) - set(COND_TYPES[1:]):
            raise ValueError(f"guide_keep={list(keep)}: expected condition types among "
                             f"{list(COND_TYPES[1:])}")
        kept = [COND_TYPES.index(t) for t in keep]
        ref = torch.isin(types, torch.tensor(kept, dtype=types.dtype, device=types.device))
        self.uncond = ctoks, cmask & ref[None]
        self.uncond[1][:, 0] = True
        if guided and self.batched:
            self.both = torch.cat([ctoks, ctoks]), torch.cat([cmask, self.uncond[1]])

    def logits(self, ids: list[Tensor], counts: Tensor, cfg_scale: float) -> list[Tensor]:
        """Per scale (B, n_s, K_s) logits, guided (uncond + w (cond - uncond)) when asked."""
        model = self.model
        if not self.guided:
            return model(ids, counts=counts, cond_tokens=self.cond)
        if self.batched:
            out = model([torch.cat([t, t]) for t in ids], counts=torch.cat([counts, counts]),
                        cond_tokens=self.both)
            pairs = [o.chunk(2) for o in out]
        else:
            pairs = zip(model(ids, counts=counts, cond_tokens=self.cond),
                        model(ids, counts=counts, cond_tokens=self.uncond), strict=True)
        # combined in float32: under bf16 autocast the difference c - u would lose its low bits
        return [u.float() + cfg_scale * (c.float() - u.float()) for c, u in pairs]
