"""The MSQ tokenizer (DESIGN.md "MSQ tokenizer"; the paper's Sec. 4.1 and Algorithm 1).

Per scale s (coarse to fine, `msq.scales`), an encoder E_s over that scale's feature channels
gives z_s `(B, n, d)` with n = ceil(T / 4). Residual quantization, coarse to fine:

    f_0 = 0
    z~_s = FSQ_s(Inter(z_s - sg(f_{s-1}), n_s))     # n_s tokens, ids = FSQ_s indices
    z^_s = Inter(z~_s, n)
    f_s  = f_{s-1} + z^_s

and one decoder D(f_S) -> features. The stop-gradient sg (as residual VQ implementations do): with
straight-through rounding, a finer residual would otherwise subtract the coarser scales'
gradient again, and the coarse encoders, starved of reconstruction signal, collapse to a few
codes (README, "The MSQ tokenizer").

Decoding a subset of scales sums only their z^_s: scales `range(s)` is the paper's "MSQ(1, s)",
all but s is "without scale s".

Conventions chosen here (see also msq/tokenizer_modules.py):
- Scales are 0-based (`preset.scales[i]`); the paper's "scale 1" is index 0.
- Ids: `encode` returns one LongTensor `(B, n_s_max)` per scale, padded with -1 beyond each
  sample's count n_s = `ScalePreset.token_counts(length)[s]`; an unbatched `(T, D)` input gives
  1-D tensors `(n_s,)`. `decode` takes the same (padding -1) and, to know the latent length n,
  either `lengths` (frames) or, when None, the count of a full-resolution scale (ref_tokens ==
  ref_steps, the last scale of every built-in preset), giving T = 4 n frames.
- Token masks come from `token_counts` (the project's one definition of n_s), not from
  nearest-interpolating a frame mask, which could disagree with it by one token.
- Features in and out of `encode`/`decode` are raw; `mean`/`std` buffers (saved in the
  checkpoint) normalise them. `forward` also takes raw features and computes the loss on
  normalised ones.
- Model space: with `root_relative` (joints66 only) the model sees the pelvis trajectory and
  every other joint relative to the pelvis (`Representation.to_root_relative`, exact and linear),
  and `mean`/`std` are statistics of those; `normalize`/`denormalize` include the change, so
  every raw-feature API is unchanged. Why: over a scene set, absolute positions spread over
  metres, and at the same normalised error the pose is lost in them (figures: README, "The MSQ
  tokenizer", and checkpoints/msq-joints66/CARD.md).

Loss (Eq. 1 as DESIGN.md gives it; the paper's full text was not available to check the norms):
    L = rec(x, x^) + 0.1 * sum_s ( mean|z_s - sg(f_s)| + mean|sg(z_s) - f_s| )
`rec` is a mean L1 over real frames and channels (`recon_loss="smooth_l1"`: Huber with beta 1,
as T2M-GPT/MoMask use). The two latent terms have the same value; they differ in where the
gradient goes (the first pulls the encoders toward the quantized sum, the second the quantizer
projections and coarser scales toward the encoders). Optional, off by default:
`partial_weight` adds, for each s < S, rec over scale s's channels of D(f_s) (so "MSQ(1, s)"
reconstructs the parts scale s covers; costs S - 1 extra decoder passes); `velocity_weight`
adds rec on the frame-to-frame differences of the features. `root_weight` scales the error of
the pelvis-owned channels inside rec: h3d263 integrates its root angular and linear velocities
over time, so a small per-frame bias there becomes a heading and position drift that dominates
MPJPE, even root-aligned (the heading turns every joint). `drift_weight` penalises that drift
directly: L1 on the running sum over the window of the raw error in the channels the
representation integrates (`Representation.integrated_channels`; h3d263: yaw and xz root
velocity, so the sum is the heading error in half-angle radians and the position error in
metres at every frame). joints66 integrates nothing, so the term is absent there.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn
from torch.nn import functional as F

from msq.checkpoint import CONFIG_NAME, build, load_weights, save_pretrained
from msq.fsq import FSQ
from msq.representation import get_representation
from msq.scales import ScalePreset, get_scale_preset
from msq.tokenizer_config import (  # noqa: F401 (DEFAULT_FPS, RECON_LOSSES: importable here)
    DEFAULT_FPS,
    RECON_LOSSES,
    TOKENIZER_FORMAT,
    TokenizerConfig,
    TokenizerError,
    TokenizerOutput,
    read_tokenizer_config,
    tokenizer_config,
)
from msq.tokenizer_modules import (
    Decoder,
    Encoder,
    batch_interpolation,
    ceil_div,
    interpolate,
    length_mask,
)
from msq_hsi.paths import checkpoint_path


def _masked_mean(x: Tensor, mask: Tensor) -> Tensor:
    """Mean of `x (B, L, C)` over the positions where `mask (B, L)` is True."""
    m = mask[..., None].to(x.dtype)
    return (x * m).sum() / (m.sum() * x.shape[-1]).clamp_min(1.0)


class MSQTokenizer(nn.Module):
    """Multi-scale FSQ motion tokenizer over one representation and one scale preset.

    `MSQTokenizer(TokenizerConfig(...))` or `MSQTokenizer(representation="joints66", ...)`;
    `from_pretrained(dir)` / `save_pretrained(dir)` for checkpoints.
    """

    def __init__(self, config: TokenizerConfig | None = None, *,
                 preset: ScalePreset | None = None, **overrides: Any) -> None:
        super().__init__()
        config = TokenizerConfig(**{**(asdict(config) if config else {}), **overrides})
        # `preset` (e.g. the one stored in a checkpoint) wins over resolving config.scales, so a
        # checkpoint made from a custom YAML file loads where that file is absent
        self.preset: ScalePreset = preset if preset is not None else get_scale_preset(
            config.scales)
        # record resolved values (the preset's name, not a YAML path; the frame rate), so
        # config.json says what the model expects
        self.config = config = replace(config, scales=self.preset.name,
                                       fps=config.resolved_fps())
        if config.recon_loss not in RECON_LOSSES:
            raise TokenizerError(f"recon_loss must be one of {list(RECON_LOSSES)}, got "
                                 f"{config.recon_loss!r}")
        if 2**config.down_t != self.preset.downsample:
            raise TokenizerError(f"down_t={config.down_t} downsamples {2**config.down_t}x but "
                                 f"scale preset {self.preset.name!r} expects "
                                 f"{self.preset.downsample}x")
        self.fps = float(config.fps)
        # h3d263's foot-contact threshold depends on the frame rate of the joints it encodes
        rep_args = {"fps": self.fps} if config.representation == "h3d263" else {}
        self.representation = get_representation(config.representation, **rep_args)
        self.dim = int(self.representation.dim)
        self.source = "<unsaved MSQTokenizer>"  # the checkpoint path once loaded (for errors)
        levels = config.levels_per_scale(len(self.preset))
        self._channels = [torch.from_numpy(c) for c in self.preset.channels(self.representation)]
        c = config
        self.encoders = nn.ModuleList(
            Encoder(len(ch), c.width, c.depth, c.dilation_growth, c.down_t, c.latent_dim)
            for ch in self._channels)
        self.quantizers = nn.ModuleList(FSQ(lv, dim=c.latent_dim) for lv in levels)
        self.decoder = Decoder(c.latent_dim, c.width, c.depth, c.dilation_growth, c.down_t,
                               self.dim)
        self.register_buffer("mean", torch.zeros(self.dim))
        self.register_buffer("std", torch.ones(self.dim))
        # rebuilt from the config, so not saved: checkpoints keep the same tensors
        weight = torch.ones(self.dim)
        weight[torch.from_numpy(self.representation.channels([0]))] = float(c.root_weight)
        self.register_buffer("channel_weight", weight, persistent=False)
        self._integrated = torch.tensor(self.representation.integrated_channels,
                                        dtype=torch.long)
        if c.root_relative and not self.representation.has_root_relative:
            raise TokenizerError(f"root_relative=true needs a representation with a root-relative "
                                 f"form (joints66); got {c.representation!r}")

    # ---- sizes and statistics -----------------------------------------------------------------

    @property
    def num_scales(self) -> int:
        return len(self.preset)

    @property
    def downsample(self) -> int:
        return self.preset.downsample

    @property
    def codebook_sizes(self) -> list[int]:
        return [q.codebook_size for q in self.quantizers]

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def set_normalization(self, mean: Any, std: Any, eps: float = 1e-4) -> None:
        """Store the per-channel statistics `(D,)` of the model-space features
        (`model_space(raw)`); std is floored at `eps` (constant channels, e.g. foot contacts that
        never fire, would otherwise divide by zero)."""
        mean = torch.as_tensor(np.asarray(mean), dtype=torch.float32).reshape(-1)
        std = torch.as_tensor(np.asarray(std), dtype=torch.float32).reshape(-1)
        if mean.numel() != self.dim or std.numel() != self.dim:
            raise TokenizerError(f"normalisation statistics must have {self.dim} entries, got "
                                 f"{mean.numel()} and {std.numel()}")
        self.mean.copy_(mean)
        self.std.copy_(std.clamp_min(eps))

    def model_space(self, raw: Any) -> Any:
        """Raw features `(..., D)` (array or tensor) -> the features the model learns: the same,
        or root-relative (module doc)."""
        return self.representation.to_root_relative(raw) if self.config.root_relative else raw

    def raw_space(self, x: Any) -> Any:
        """The inverse of `model_space`."""
        return self.representation.from_root_relative(x) if self.config.root_relative else x

    def normalize(self, x: Tensor) -> Tensor:
        """Raw features -> normalised model-space features."""
        return (self.model_space(x) - self.mean) / self.std

    def denormalize(self, x: Tensor) -> Tensor:
        """Normalised model-space features -> raw features."""
        return self.raw_space(x * self.std + self.mean)

    @property
    def feature_mean(self) -> Tensor:
        """`(D,)` mean of the raw training features (`raw_space` is linear, so it maps means)."""
        return self.raw_space(self.mean)

    # ---- input checks -------------------------------------------------------------------------

    def _prepare(self, feats: Any, lengths: Any) -> tuple[Tensor, Tensor, bool]:
        """Raw features -> `(normalised x (B, T, D) float32, lengths (B,) int64, batched)` with
        padded frames zeroed; TokenizerError for anything the model cannot take."""
        device = self.mean.device
        x = torch.as_tensor(np.asarray(feats) if not isinstance(feats, Tensor) else feats)
        if not (x.dtype.is_floating_point or x.dtype in (torch.int32, torch.int64)):
            raise TokenizerError(f"features must be numeric, got dtype {x.dtype}")
        batched = x.ndim == 3
        if x.ndim == 2:
            x = x[None]
        if x.ndim != 3 or x.shape[-1] != self.dim:
            raise TokenizerError(
                f"features of shape {tuple(x.shape)}: the tokenizer {self.source} "
                f"(representation {self.config.representation!r}) expects (T, {self.dim}) or "
                f"(B, T, {self.dim})")
        x = x.to(device=device, dtype=torch.float32)
        B, T, _ = x.shape
        if lengths is None:
            lengths = torch.full((B,), T, dtype=torch.int64)
        lengths = torch.as_tensor(np.asarray(lengths) if not isinstance(lengths, Tensor)
                                  else lengths).reshape(-1).to(torch.int64).to(device)
        if lengths.numel() != B or (lengths > T).any() or (lengths < 1).any():
            raise TokenizerError(f"lengths {lengths.tolist()} do not fit {B} motion(s) padded "
                                 f"to {T} frames")
        short = (lengths < self.downsample).nonzero()
        if len(short):
            b = int(short[0])
            raise TokenizerError(
                f"motion {b} has {int(lengths[b])} frame(s), shorter than one latent step: the "
                f"tokenizer {self.source} needs at least {self.downsample} frames")
        real = length_mask(lengths, T)
        bad = (~torch.isfinite(x)) & real[..., None]
        if bad.any():
            b, t, c = (int(v) for v in bad.nonzero()[0])
            raise TokenizerError(
                f"features contain NaN/inf (first at motion {b}, frame {t}, channel {c}); the "
                f"tokenizer {self.source} expects finite raw {self.config.representation} "
                "features")
        # where, not multiply: NaN/inf in the padding must not survive as NaN * 0
        return torch.where(real[..., None], self.normalize(x), 0.0), lengths, batched

    # ---- Algorithm 1 --------------------------------------------------------------------------

    def _counts(self, latent_lengths: Tensor) -> Tensor:
        """`(B,)` latent steps n -> `(B, S)` tokens per scale (token_counts depends on n only)."""
        rows = [self.preset.token_counts(int(n) * self.downsample) for n in latent_lengths]
        return torch.tensor(rows, dtype=torch.int64, device=latent_lengths.device)

    def encode_latents(self, x: Tensor, lengths: Tensor) -> tuple[list[Tensor], Tensor]:
        """Normalised features `(B, T, D)` -> `([z_s (B, n, d)], n (B,))`."""
        xt = x.transpose(1, 2)
        zs, n = [], lengths
        for enc, ch in zip(self.encoders, self._channels, strict=True):
            z, n = enc(xt[:, ch.to(x.device)], lengths)
            zs.append(z.transpose(1, 2))
        return zs, n

    def quantize(self, zs: Sequence[Tensor], latent_lengths: Tensor
                 ) -> tuple[list[Tensor], list[Tensor], Tensor]:
        """Residual FSQ coarse to fine: `z_s` -> `(ids per scale (B, n_s_max), f_s per scale
        (B, n, d), counts (B, S))`."""
        counts = self._counts(latent_lengths)
        n_list, n_max = latent_lengths.tolist(), zs[0].shape[1]
        f = torch.zeros_like(zs[0])
        ids, sums = [], []
        for s, (z, fsq) in enumerate(zip(zs, self.quantizers, strict=True)):
            k = counts[:, s].tolist()
            down = batch_interpolation(n_list, k, n_max, max(k), z.device)
            up = batch_interpolation(k, n_list, max(k), n_max, z.device)
            q, idx = fsq(interpolate(z - f.detach(), down))
            f = f + interpolate(q, up)
            ids.append(idx.masked_fill(~length_mask(counts[:, s], max(k)), -1))
            sums.append(f)
        return ids, sums, counts

    def decode_latent(self, f: Tensor, lengths: Tensor) -> Tensor:
        """`f (B, n, d)` -> normalised features `(B, T_max, D)` for frame `lengths (B,)`."""
        out = self.decoder(f.transpose(1, 2), lengths).transpose(1, 2)
        return out[:, : int(lengths.max())]

    def forward(self, feats: Tensor, lengths: Tensor | None = None) -> TokenizerOutput:
        """Raw features `(B, T, D)` (+ real `lengths (B,)`) -> reconstruction, ids and loss."""
        x, lengths, _ = self._prepare(feats, lengths)
        # frames past the longest length are padding of every motion: drop them, since the
        # decoder's output stops at the longest length (a batch of windows all shorter than
        # the training window used to fail with a size mismatch in the loss)
        x = x[:, : int(lengths.max())]
        zs, n = self.encode_latents(x, lengths)
        ids, sums, counts = self.quantize(zs, n)
        recon = self.decode_latent(sums[-1], lengths)
        frames = length_mask(lengths, x.shape[1])
        steps = length_mask(n, zs[0].shape[1])
        cfg = self.config
        losses = {"recon": self._rec(recon, x, frames)}
        commit = sum(_masked_mean((z - f.detach()).abs(), steps) + _masked_mean(
            (z.detach() - f).abs(), steps) for z, f in zip(zs, sums, strict=True))
        losses["commit"] = commit
        loss = losses["recon"] + cfg.commit_weight * commit
        if cfg.partial_weight > 0:
            part = [self._rec(self.decode_latent(f, lengths)[..., ch], x[..., ch], frames, ch)
                    for f, ch in zip(sums[:-1], self._channels[:-1], strict=True)]
            losses["partial"] = sum(part, recon.new_zeros(())) / max(len(part), 1)
            loss = loss + cfg.partial_weight * losses["partial"]
        if cfg.velocity_weight > 0:
            vmask = frames[:, 1:] & frames[:, :-1]
            losses["velocity"] = self._rec(recon.diff(dim=1), x.diff(dim=1), vmask)
            loss = loss + cfg.velocity_weight * losses["velocity"]
        if cfg.drift_weight > 0 and len(self._integrated):
            losses["drift"] = self._drift(recon, x, frames)
            loss = loss + cfg.drift_weight * losses["drift"]
        raw = torch.where(frames[..., None], self.denormalize(recon), 0.0)
        return TokenizerOutput(raw, loss, losses, ids, zs, sums, lengths, n, counts)

    def _rec(self, pred: Tensor, target: Tensor, mask: Tensor,
             channels: Tensor | None = None) -> Tensor:
        """Masked mean of the per-channel error of `pred`, `target` `(B, T, C)`; `channels
        (C,)` says which feature channels they hold (None = all), to pick their weights."""
        if self.config.recon_loss == "smooth_l1":
            err = F.smooth_l1_loss(pred, target, reduction="none")
        else:
            err = (pred - target).abs()
        w = self.channel_weight if channels is None else self.channel_weight[channels]
        return _masked_mean(err * w, mask)  # w is all ones at root_weight 1: exactly Eq. 1

    def _drift(self, pred: Tensor, target: Tensor, mask: Tensor) -> Tensor:
        """Masked mean |running sum over time| of the raw error in the integrated channels of
        normalised `pred`, `target` `(B, T, D)`: the heading (half-angle radians) and root
        position (metres) drift the decoded motion would have at each frame of the window."""
        ch = self._integrated
        err = (pred[..., ch] - target[..., ch]) * self.std[ch]
        return _masked_mean(torch.where(mask[..., None], err, 0.0).cumsum(dim=1).abs(), mask)

    # ---- public token API ---------------------------------------------------------------------

    @torch.no_grad()
    def encode(self, feats: Any, lengths: Any = None) -> list[Tensor]:
        """Raw features `(B, T, D)` tensor/array (with real `lengths (B,)`, default all T) or one
        motion `(T, D)` -> ids per scale: `(B, n_s_max)` int64 padded with -1, or `(n_s,)`."""
        x, lengths, batched = self._prepare(feats, lengths)
        ids, _, _ = self.quantize(*self.encode_latents(x, lengths))
        return ids if batched else [i[0] for i in ids]

    def latent_from_ids(self, ids: Sequence[Any], scales: Iterable[int] | None = None,
                        lengths: Any = None) -> tuple[Tensor, Tensor, bool]:
        """Ids per scale -> `(f (B, n, d) summed over `scales`, frame lengths (B,), batched)`."""
        ids, lengths, batched = self._check_ids(ids, lengths)
        n = ceil_div(lengths, self.downsample)
        n_list, n_max = n.tolist(), int(n.max())
        wanted = list(range(self.num_scales)) if scales is None else sorted(set(scales))
        if not wanted or any(not 0 <= s < self.num_scales for s in wanted):
            raise TokenizerError(f"scales {wanted} must be a non-empty subset of 0..."
                                 f"{self.num_scales - 1} (0-based: range(s) is MSQ(1, s))")
        dtype = self.mean.dtype
        f = torch.zeros(len(n_list), n_max, self.config.latent_dim, dtype=dtype,
                        device=self.mean.device)
        for s in wanted:
            idx = ids[s]
            k = (idx >= 0).sum(1).tolist()
            q = self.quantizers[s].decode(idx.clamp_min(0))
            up = batch_interpolation(k, n_list, idx.shape[1], n_max, f.device)
            f = f + interpolate(q, up)
        return f, lengths, batched

    @torch.no_grad()
    def decode(self, ids: Sequence[Any], scales: Iterable[int] | None = None,
               lengths: Any = None) -> Tensor:
        """Ids per scale (as `encode` returns them) -> raw features `(B, T_max, D)` (zeros on
        padded frames) or `(T, D)` for unbatched ids. `scales`: 0-based subset to decode (None =
        all); `lengths`: frames per motion (None: 4 x the latent steps, see the module doc)."""
        f, lengths, batched = self.latent_from_ids(ids, scales, lengths)
        out = self.decode_latent(f, lengths)
        out = torch.where(length_mask(lengths, out.shape[1])[..., None], self.denormalize(out),
                          0.0)
        return out if batched else out[0]

    def _check_ids(self, ids: Sequence[Any], lengths: Any) -> tuple[list[Tensor], Tensor, bool]:
        if len(ids) != self.num_scales:
            raise TokenizerError(f"expected ids for {self.num_scales} scales (preset "
                                 f"{self.preset.name!r} of {self.source}), got {len(ids)}")
        dev = self.mean.device
        tens = [torch.as_tensor(np.asarray(i) if not isinstance(i, Tensor) else i).to(dev)
                for i in ids]
        batched = tens[0].ndim == 2
        tens = [t if t.ndim == 2 else t[None] for t in tens]
        if any(t.ndim != 2 or t.dtype.is_floating_point or t.shape[0] != tens[0].shape[0]
               for t in tens):
            raise TokenizerError("ids must be integer tensors, all (n_s,) or all (B, n_s)")
        tens = [t.to(torch.int64) for t in tens]
        for s, (t, size) in enumerate(zip(tens, self.codebook_sizes, strict=True)):
            if (t < -1).any() or (t >= size).any():
                raise TokenizerError(f"scale {s} ids must be in [0, {size}) or -1 (padding)")
            valid = t >= 0
            if (valid[:, 1:] & ~valid[:, :-1]).any():
                raise TokenizerError(f"scale {s} ids: -1 padding must come after the real ids")
        counts = torch.stack([(t >= 0).sum(1) for t in tens], 1)
        if lengths is None:
            full = [s for s, sc in enumerate(self.preset) if sc.ref_tokens == self.preset.ref_steps]
            if not full:
                raise TokenizerError(f"preset {self.preset.name!r} has no full-resolution scale; "
                                     "pass lengths= (frames per motion) to decode")
            lengths = counts[:, full[0]] * self.downsample
        else:
            lengths = torch.as_tensor(np.asarray(lengths) if not isinstance(lengths, Tensor)
                                      else lengths).reshape(-1).to(torch.int64).to(dev)
        if lengths.numel() != counts.shape[0] or (lengths < self.downsample).any():
            raise TokenizerError(f"lengths {lengths.tolist()} must give one length >= "
                                 f"{self.downsample} frames per motion ({counts.shape[0]})")
        expected = self._counts(ceil_div(lengths, self.downsample))
        if not torch.equal(counts, expected):
            b = int((counts != expected).any(1).nonzero()[0])
            raise TokenizerError(
                f"motion {b}: token counts per scale {counts[b].tolist()} do not match "
                f"{expected[b].tolist()}, the counts of preset {self.preset.name!r} for "
                f"{int(lengths[b])} frames")
        return tens, lengths, batched

    # ---- checkpoints ----------------------------------------------------------------------------

    def save_pretrained(self, directory: str | os.PathLike) -> Path:
        """Write `model.safetensors`, then `config.json` (config, preset, width) into
        `directory`, each atomically (msq.checkpoint)."""
        payload = {"config": asdict(self.config), "scale_preset": self.preset.to_dict(),
                   "feature_dim": self.dim, "num_parameters": self.num_parameters()}
        return save_pretrained(directory, TOKENIZER_FORMAT, payload, {"model": self})

    @classmethod
    def from_pretrained(cls, directory: str | os.PathLike,
                        map_location: str | torch.device = "cpu") -> MSQTokenizer:
        """Load a folder written by `save_pretrained`, in eval mode; CheckpointError (or
        MissingCheckpointFile, a FileNotFoundError) names the file and what was expected."""
        directory = checkpoint_path(directory)
        config, preset = read_tokenizer_config(directory)
        cfg_path = Path(directory) / CONFIG_NAME
        model = build(cfg_path, cls, config, preset=preset)
        c = model.config
        load_weights(directory, "model", model, TOKENIZER_FORMAT, "the tokenizer's weights",
                     describe=f"(representation={c.representation}, scales={c.scales}, "
                              f"width={c.width}, depth={c.depth}, latent_dim={c.latent_dim})")
        model.source = str(cfg_path)
        return model.to(map_location).eval()
