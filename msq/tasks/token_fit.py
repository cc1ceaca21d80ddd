"""Fitting token ids through the frozen decoder: the tasks' way of making tokens carry what
they are given (trajectory control's pelvis path, inpainting's kept part).

The ids of a scale are a short sequence over a small grid (FSQ), so they can be fitted: start
from given ids, descend on a loss of the decoded raw features over the pre-rounding FSQ values
of the tokens that may move, rounding to the grid with a straight-through estimator, and keep
the best grid point seen. The tokenizer's weights get no gradient.

- `fit_pelvis_ids` (control): the scale-1 ids whose own decode, MSQ(1, 1), follows an asked
  path. The encoder's ids of a path drawn on the mean pose (`msq.tasks.control.
  trajectory_features`) decode to one tens of centimetres off: the scale-1 encoder was trained
  on real motions, whose yaw rate sways with the gait and whose pelvis moves with the body.
- `kept_part_loss` + `fit_ids` (inpainting): the sampled ids moved, where they are not the
  source's, until the decoded kept part matches the source (joints relative to their frame's
  pelvis, the task table's measure) while the generated part stays near what was sampled.

Shapes: raw h3d263 features `(T, 263)`; paths and joints in h3d263's canonical y-up frame
(what `recover_root` / `recover_from_ric` give), metres.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor

from msq.fsq import bound, codes_to_indices, round_ste
from msq.tokenizer_modules import batch_interpolation, interpolate

if TYPE_CHECKING:
    from msq.tokenizer import MSQTokenizer


def fit_tensor(x: Any, device: torch.device) -> Tensor:
    """An array or tensor (any device, grad or not) -> a float32 tensor on `device`, made
    outside inference mode so that autograd may save it."""
    with torch.inference_mode(False):
        if isinstance(x, Tensor):
            return x.detach().to(device, torch.float32).clone()
        return torch.as_tensor(np.asarray(x), dtype=torch.float32, device=device)


@dataclass(frozen=True)
class Fit:
    """Fitted ids per scale `(1, n_s_max)` (padded with -1 as given) and the loss of the given
    ids and of the fitted ones."""

    ids: list[Tensor]
    first_loss: float
    best_loss: float


def _yaw(raw: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """(cos, sin of the root yaw, world x, z of the root) per frame `(..., T)`: h3d263's
    integration of the half-angle yaw rate and the facing-frame xz velocity."""
    zero = raw[..., :1, 0].new_zeros(raw.shape[:-2] + (1,))
    angle = 2.0 * torch.cat([zero, torch.cumsum(raw[..., :-1, 0], dim=-1)], dim=-1)
    vx = torch.cat([zero, raw[..., :-1, 1]], dim=-1)
    vz = torch.cat([zero, raw[..., :-1, 2]], dim=-1)
    cos, sin = torch.cos(angle), torch.sin(angle)
    return cos, sin, torch.cumsum(cos * vx - sin * vz, dim=-1), torch.cumsum(
        sin * vx + cos * vz, dim=-1)


def reads_features(tokenizer: MSQTokenizer) -> bool:
    """Whether the fits here can read this tokenizer's raw features: they integrate joints with
    h3d263's formulas (`joints_from_features`), so joints66 and root-relative tokenizers keep
    their tokens as sampled."""
    return tokenizer.config.representation == "h3d263" and not tokenizer.config.root_relative


def check_path(path: Tensor, frames: int, name: str) -> None:
    """ValueError unless `path` is `(K, 3)` finite root positions with 1 <= K <= `frames`."""
    if path.ndim != 2 or path.shape[1] != 3 or not 1 <= len(path) <= frames:
        raise ValueError(f"{name}: expected (K, 3) root positions with 1 <= K <= {frames}, "
                         f"got shape {tuple(path.shape)}")
    if not bool(torch.isfinite(path).all()):
        raise ValueError(f"{name}: NaN or inf in the root positions")


def root_path(raw: Tensor) -> Tensor:
    """Raw h3d263 features `(..., T, 263)` -> root positions `(..., T, 3)` (canonical y-up),
    differentiable: `msq.representation.h3d263.recover_root` written in torch."""
    _, _, x, z = _yaw(raw)
    return torch.stack([x, raw[..., 3], z], dim=-1)


def joints_from_features(raw: Tensor) -> Tensor:
    """Raw h3d263 features `(T, 263)` -> joints `(T, 22, 3)` (canonical y-up), differentiable:
    `recover_from_ric` written in torch (ric turned by the integrated yaw, moved to the root)."""
    cos, sin, x, z = _yaw(raw)
    ric = raw[:, 4:67].reshape(-1, 21, 3)
    c, s = cos[:, None], sin[:, None]
    body = torch.stack([c * ric[..., 0] - s * ric[..., 2] + x[:, None], ric[..., 1],
                        s * ric[..., 0] + c * ric[..., 2] + z[:, None]], dim=-1)
    return torch.cat([torch.stack([x, raw[:, 3], z], dim=-1)[:, None], body], dim=1)


def pelvis_relative(joints: Tensor) -> Tensor:
    """`(T, J, 3)` y-up -> joints relative to their frame's pelvis, the pelvis row keeping its
    height (`msq.tasks.inpaint`'s measure, in y-up)."""
    out = joints - joints[:, :1]
    pelvis = torch.stack([out[:, 0, 0], joints[:, 0, 1], out[:, 0, 2]], dim=-1)
    return torch.cat([pelvis[:, None], out[:, 1:]], dim=1)


def fit_ids(tokenizer: MSQTokenizer, ids: Sequence[Tensor], movable: Sequence[Tensor],
            frames: int, loss: Callable[[Tensor], Tensor], iters: int, lr: float = 0.2,
            scales: Sequence[int] | None = None,
            start: dict[int, Tensor] | None = None) -> Fit:
    """Ids per scale `(1, n_s_max)` (-1 padding) and `movable` per scale `(1, n_s_max)` bool ->
    `Fit`: the movable tokens moved for `iters` Adam steps of `lr` (grid units: 0.2 moves about
    a fifth of a level per step) to lower `loss(raw features (frames, D))` of the decode of
    `scales` (None = all). `start`: pre-rounding values `(1, n_s, C)` to start scale s from
    (the encoder's, which round to `ids[s]`; default: the grid points of `ids[s]`). Runs with
    autograd even under no_grad / inference_mode."""
    if iters < 0:
        raise ValueError(f"iters={iters}: expected a number of fitting steps >= 0")
    tok = tokenizer
    if len(ids) != tok.num_scales or len(movable) != tok.num_scales:
        raise ValueError(f"ids / movable: expected {tok.num_scales} scales, got {len(ids)} / "
                         f"{len(movable)}")
    want = tok.preset.token_counts(frames)
    for s, (i, m) in enumerate(zip(ids, movable, strict=True)):
        if i.ndim != 2 or i.shape[0] != 1 or m.shape != i.shape:
            raise ValueError(f"scale {s}: expected ids and movable of one motion, shape "
                             f"(1, n_s), got {tuple(i.shape)} and {tuple(m.shape)}")
        if int((i[0] >= 0).sum()) != want[s]:
            raise ValueError(f"scale {s}: {int((i[0] >= 0).sum())} ids, but {frames} frames "
                             f"take {want[s]}")
    with torch.inference_mode(False), torch.enable_grad():
        return _fit(tok, ids, movable, frames, loss, iters, lr, scales, start or {})


def _fit(tok: MSQTokenizer, ids: Sequence[Tensor], movable: Sequence[Tensor], frames: int,
         loss: Callable[[Tensor], Tensor], iters: int, lr: float,
         scales: Sequence[int] | None, start: dict[int, Tensor]) -> Fit:
    device = tok.mean.device
    wanted = list(range(tok.num_scales)) if scales is None else sorted(set(scales))
    steps = -(-frames // tok.downsample)
    lengths = torch.tensor([frames], device=device)
    parts = []   # per scale: (fsq, values, half width, low, high, upsampling, movable mask)
    for s in wanted:
        fsq, idx = tok.quantizers[s], ids[s].to(device)
        count = int((idx[0] >= 0).sum())
        levels = torch.tensor(fsq.levels, device=device)
        half = torch.div(levels, 2, rounding_mode="floor").to(tok.mean.dtype)
        values = start[s][:, :count] if s in start else (
            fsq.codes(idx[:, :count].clamp_min(0)) * half)
        values = values.detach().to(device, half.dtype).clone().requires_grad_(True)
        parts.append((fsq, values, half, -half, (levels - 1).to(half.dtype) - half,
                      batch_interpolation([count], [steps], count, steps, device),
                      movable[s][:, :count, None].to(device, half.dtype)))

    def grid(values: Tensor, low: Tensor, high: Tensor) -> Tensor:
        # a value past the grid's edge rounds to the edge and gets no gradient there (it stays
        # at the edge code); what the task table measured
        return round_ste(torch.maximum(torch.minimum(values, high), low))

    opt = torch.optim.Adam([p[1] for p in parts], lr=lr)
    best: tuple[float, list[Tensor]] | None = None
    first = 0.0
    for step in range(iters + 1):
        ints = [grid(v, lo, hi) for _, v, _, lo, hi, _, _ in parts]
        f = sum(interpolate(fsq.project_out(i / half), up)
                for (fsq, _, half, _, _, up, _), i in zip(parts, ints, strict=True))
        value = loss(tok.denormalize(tok.decode_latent(f, lengths))[0, :frames])
        now = float(value.detach())
        if step == 0:
            first = now
        if best is None or now < best[0]:
            best = (now, [i.detach().clone() for i in ints])
        if step == iters:
            break
        # autograd.grad, not backward: the tokenizer's weights must not collect gradients
        grads = torch.autograd.grad(value, [p[1] for p in parts])
        for (_, v, *_, mask), g in zip(parts, grads, strict=True):
            v.grad = g * mask
        opt.step()
    assert best is not None
    out = [i.clone().cpu() for i in ids]
    for s, (fsq, _, half, *_), ints in zip(wanted, parts, best[1], strict=True):
        out[s][:, : ints.shape[1]] = codes_to_indices(ints / half, fsq.levels).cpu()
    return Fit(ids=out, first_loss=first, best_loss=best[0])


@dataclass(frozen=True)
class PelvisFit:
    """The fitted scale-1 ids `(n_1,)`, the mean path error (metres) of MSQ(1, 1) before (the
    encoder's ids) and after fitting, and the encoder's ids of every scale `(1, n_s)` (what
    the fit started from; a caller fixing scale 1 needs them and need not encode again)."""

    ids: Tensor
    encoded_error_m: float
    fitted_error_m: float
    encoded: list[Tensor]


def fit_pelvis_ids(tokenizer: MSQTokenizer, feats: Any, target: Any | None = None,
                   iters: int = 40, lr: float = 0.2) -> PelvisFit:
    """Raw features `(T, D)` -> scale-1 ids whose MSQ(1, 1) decode follows `target` `(K, 3)`
    over the first K <= T frames (canonical y-up root positions; None = all T frames of the path
    the features themselves integrate to, which for trajectory features is the asked path
    exactly; frames past K are free), starting from the encoder's ids."""
    raw = fit_tensor(feats, tokenizer.mean.device)
    frames = len(raw)
    goal = root_path(raw) if target is None else fit_tensor(target, raw.device)
    check_path(goal, frames, "target")
    tok = tokenizer
    with torch.no_grad():  # the encoder's ids and their values before rounding
        x, lengths, _ = tok._prepare(raw[None], None)
        zs, steps = tok.encode_latents(x, lengths)
        ids, _, counts = tok.quantize(zs, steps)
        n, k = int(steps[0]), int(counts[0, 0])
        down = batch_interpolation([n], [k], n, k, x.device)
        fsq = tok.quantizers[0]
        pre = bound(fsq.project_in(interpolate(zs[0], down)), fsq.levels)   # (1, n_1, C)
    ids = [i.cpu() for i in ids]
    encoded = [i.clone() for i in ids]
    movable = [torch.zeros_like(i, dtype=torch.bool) for i in ids]
    movable[0] = ids[0] >= 0

    def path_error(out: Tensor) -> Tensor:
        return (root_path(out)[: len(goal)] - goal).norm(dim=-1).mean()

    fit = fit_ids(tok, ids, movable, frames, path_error, iters, lr, scales=[0], start={0: pre})
    return PelvisFit(ids=fit.ids[0][0], encoded_error_m=fit.first_loss,
                     fitted_error_m=fit.best_loss, encoded=encoded)


def kept_part_loss(source: Any, rows: Any, cols: Any, sampled: Tensor, free: Tensor,
                   std: Tensor, reg_weight: float) -> Callable[[Tensor], Tensor]:
    """The inpainting fit's loss on raw features `(T, D)`: the mean distance (m) of the kept
    part (`rows` frames x `cols` joints, index or slice) of the pelvis-relative joints from the
    source's (raw features `source (T, D)`), plus `reg_weight` x the mean absolute change from
    the sampled raw features `sampled (T, D)`, in units of the tokenizer's `std (D,)`, where
    `free (T, D)` (bool) says they were generated (what should stay as the transformer drew
    it)."""
    if not (np.isfinite(reg_weight) and reg_weight >= 0):
        raise ValueError(f"reg_weight={reg_weight}: expected a finite weight >= 0")
    device = sampled.device
    sampled, std = fit_tensor(sampled, device), fit_tensor(std, device)
    with torch.inference_mode(False):   # autograd saves these: no inference tensors
        free = torch.as_tensor(free).detach().to(device, torch.bool).clone()
        if isinstance(rows, (Tensor, np.ndarray)):
            rows = torch.as_tensor(rows).detach().to(device).clone()
        want = pelvis_relative(joints_from_features(fit_tensor(source, device)))[rows][:, cols]
    regularised = reg_weight > 0 and bool(free.any())

    def loss(raw: Tensor) -> Tensor:
        got = pelvis_relative(joints_from_features(raw))[rows][:, cols]
        kept = (got - want).norm(dim=-1).mean()
        if not regularised:
            return kept
        return kept + reg_weight * ((raw - sampled) / std).abs()[free].mean()

    return loss
