"""The stage-1 network: a text-conditioned point network in plain torch (no compiled point ops).

    points (B, N, F)  --set abstraction, 512 centres x 16 neighbours-->  (B, 512, W1)
                      --set abstraction, 128 centres x 16 neighbours-->  (B, 128, W2)
                      --2 transformer layers: self-attention + cross-attention to the words-->
                      --feature propagation 128 -> 512 -> N (3-NN inverse-distance weights)-->
                      --per-point head-->  (B, N, 6)  the normalised affordance map

Point features F: the crop-frame xyz (m), rgb in [0, 1], and, with `semantic`, a learned
embedding of the point's NYU40 label (what afford-motion's frozen pretrained point features
carry; every scene here has labelled instances). The sentence embedding modulates every stage
(FiLM: per-channel scale and shift), and the 128 centre tokens attend to the sentence's word
tokens, so "the chair next to the desk" can pick one chair among several.

`objective="regression"` predicts the map directly (MSE); `objective="diffusion"` is the same
network fed the noisy map and the timestep, predicting the clean map (x0, as afford-motion) and
sampled with a few DDIM steps (`AffordanceModel.predict`). The geometry (centres, neighbours,
interpolation) comes from `affordance.geometry.Geometry`, computed outside the network.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from affordance.geometry import gather
from affordance.maps import JOINTS

NUM_LABELS = 41          # NYU40 ids 1..40 and 0 = unlabelled
OBJECTIVES = ("regression", "diffusion")


@dataclass
class AffordanceConfig:
    """The network's shape (the `model:` section of configs/train/affordance.yaml)."""

    width1: int = 48
    width2: int = 128
    point_width: int = 32         # the per-point layer (N points: kept narrow for speed)
    heads: int = 4
    layers: int = 2
    text_dim: int = 384
    semantic: bool = True         # NYU40 label embedding as a point feature
    label_dim: int = 16
    objective: str = "regression"  # regression | diffusion
    diffusion_steps: int = 100    # training timesteps of the diffusion objective
    sample_steps: int = 10        # DDIM steps at inference (diffusion)
    dropout: float = 0.0
    text_drop: float = 0.1        # sentence dropped in training (also the text-blind switch)

    def __post_init__(self) -> None:
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective={self.objective!r}: expected one of {list(OBJECTIVES)}")
        if self.width2 % self.heads:
            raise ValueError(f"width2={self.width2} is not divisible by heads={self.heads}")
        if not 0.0 <= self.text_drop <= 1.0:
            raise ValueError(f"text_drop={self.text_drop}: expected a probability")

    @classmethod
    def from_dict(cls, data: dict) -> AffordanceConfig:
        known = {f.name for f in fields(cls)}
        if unknown := set(data) - known:
            raise ValueError(f"unknown affordance config keys {sorted(unknown)}")
        return cls(**data)

    def to_dict(self) -> dict:
        return asdict(self)


def mlp(*widths: int, norm: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in zip(widths[:-1], widths[1:], strict=True):
        layers += [nn.Linear(a, b), *([nn.LayerNorm(b)] if norm else []), nn.GELU()]
    return nn.Sequential(*layers)


class FiLM(nn.Module):
    """x * (1 + gamma(c)) + beta(c): the condition `c` (B, C) scales and shifts channels."""

    def __init__(self, cond_dim: int, width: int) -> None:
        super().__init__()
        self.proj = nn.Linear(cond_dim, 2 * width)
        nn.init.zeros_(self.proj.weight)
        nn.init.zeros_(self.proj.bias)

    def forward(self, x: Tensor, c: Tensor) -> Tensor:
        gamma, beta = self.proj(c).chunk(2, dim=-1)
        shape = (x.shape[0],) + (1,) * (x.dim() - 2) + (x.shape[-1],)
        return x * (1 + gamma.view(shape)) + beta.view(shape)


class SetAbstraction(nn.Module):
    """Centres with their neighbours' features (and positions relative to the centre) through
    a shared MLP, max-pooled: (B, M, C_in), groups (B, S, k) -> (B, S, C_out)."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.mlp = mlp(c_in + 3, c_out, c_out)

    def forward(self, xyz: Tensor, feats: Tensor, centres: Tensor, groups: Tensor
                ) -> tuple[Tensor, Tensor]:
        centre_xyz = gather(xyz, centres)                                 # (B, S, 3)
        local = gather(xyz, groups) - centre_xyz[:, :, None]              # (B, S, k, 3)
        out = self.mlp(torch.cat([local, gather(feats, groups)], -1)).amax(2)
        return centre_xyz, out


def interpolate(feats: Tensor, idx: Tensor, weights: Tensor) -> Tensor:
    """Inverse-distance interpolation: feats (B, S, C), idx / weights (B, M, 3) -> (B, M, C)."""
    return (gather(feats, idx) * weights[..., None]).sum(2)


def timestep_embedding(t: Tensor, dim: int) -> Tensor:
    """(B,) integer or float timesteps -> (B, dim) sinusoidal features."""
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=t.device) / half)
    ang = t.float()[:, None] * freqs[None]
    return torch.cat([ang.sin(), ang.cos()], -1)


class AffordanceNet(nn.Module):
    """The network of the module docstring."""

    def __init__(self, cfg: AffordanceConfig) -> None:
        super().__init__()
        self.cfg = cfg
        w1, w2 = cfg.width1, cfg.width2
        point_in = 6 + (cfg.label_dim if cfg.semantic else 0)
        point_in += len(JOINTS) if cfg.objective == "diffusion" else 0
        cond = cfg.text_dim + (w2 if cfg.objective == "diffusion" else 0)
        self.label = nn.Embedding(NUM_LABELS, cfg.label_dim) if cfg.semantic else None
        self.null_text = nn.Parameter(torch.zeros(cfg.text_dim))
        self.sa1 = SetAbstraction(point_in, w1)
        self.sa2 = SetAbstraction(w1, w2)
        self.film1, self.film2 = FiLM(cond, w1), FiLM(cond, w2)
        self.pos2 = nn.Linear(3, w2)
        self.words = nn.Linear(cfg.text_dim, w2)
        self.blocks = nn.ModuleList(nn.TransformerDecoderLayer(
            w2, cfg.heads, 4 * w2, cfg.dropout, batch_first=True, norm_first=True)
            for _ in range(cfg.layers))
        self.fp2 = mlp(w2 + w1, w2, w1)
        self.film_out = FiLM(cond, w1)
        # the map is smooth (sigma 0.8 m): most of it is read at the 512 centres and
        # interpolated; a narrow per-point layer adds what a point's own height and label say
        self.point = mlp(w1 + point_in, cfg.point_width, norm=False)
        self.head = nn.Linear(cfg.point_width, len(JOINTS))

    def point_features(self, xyz: Tensor, rgb: Tensor, label: Tensor | None,
                       noisy: Tensor | None) -> Tensor:
        parts = [xyz, rgb]
        if self.label is not None:
            if label is None:
                raise ValueError("this model reads point labels (semantic=True): pass label")
            parts.append(self.label(label.clamp(0, NUM_LABELS - 1)))
        if self.cfg.objective == "diffusion":
            if noisy is None:
                raise ValueError("the diffusion objective needs the noisy map")
            parts.append(noisy)
        return torch.cat(parts, -1)

    def forward(self, xyz: Tensor, rgb: Tensor, geo: dict[str, Tensor], sentence: Tensor,
                words: Tensor | None = None, words_mask: Tensor | None = None,
                label: Tensor | None = None, noisy: Tensor | None = None,
                t: Tensor | None = None, text_keep: Tensor | None = None) -> Tensor:
        """xyz, rgb (B, N, 3); geo: `Geometry.tensors()`; sentence (B, Dt); words (B, L, Dt)
        with words_mask (B, L); label (B, N) NYU40 ids; noisy (B, N, 6) and t (B,) for the
        diffusion objective; text_keep (B,) bool: False replaces the text by the learned null
        (condition dropout / a text-blind forward). -> (B, N, 6) normalised map."""
        b = xyz.shape[0]
        keep = torch.ones(b, dtype=torch.bool, device=xyz.device) if text_keep is None \
            else text_keep.to(xyz.device)
        sentence = torch.where(keep[:, None], sentence, self.null_text.expand(b, -1))
        cond = sentence
        if self.cfg.objective == "diffusion":
            cond = torch.cat([sentence, timestep_embedding(t, self.cfg.width2)], -1)
        f0 = self.point_features(xyz, rgb, label, noisy)                      # (B, N, F)
        xyz1, f1 = self.sa1(xyz, f0, geo["centres1"], geo["groups1"])         # (B, 512, W1)
        f1 = self.film1(f1, cond)
        xyz2, f2 = self.sa2(xyz1, f1, geo["centres2"], geo["groups2"])        # (B, 128, W2)
        f2 = self.film2(f2 + self.pos2(xyz2), cond)
        if words is not None:
            memory = self.words(words)
            pad = ~words_mask if words_mask is not None else None
            if pad is not None:
                pad = pad | ~keep[:, None]          # dropped text: no words either ...
                pad[:, 0] = False                   # ... but attention needs one key
                memory = torch.where(keep[:, None, None], memory, torch.zeros_like(memory))
        else:
            memory, pad = self.words(sentence)[:, None], None
        for block in self.blocks:
            f2 = block(f2, memory, memory_key_padding_mask=pad)
        up = self.film_out(self.fp2(torch.cat([interpolate(f2, geo["up2"], geo["up2_w"]), f1],
                                              -1)), cond)                          # (B, 512, W1)
        out = self.point(torch.cat([interpolate(up, geo["up1"], geo["up1_w"]), f0], -1))
        return self.head(out)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())


def diffusion_schedule(steps: int) -> Tensor:
    """alpha_bar (steps + 1,): the cosine schedule (Nichol & Dhariwal), alpha_bar[0] = 1."""
    s = 0.008
    u = torch.linspace(0, 1, steps + 1, dtype=torch.float64)
    f = torch.cos((u + s) / (1 + s) * math.pi / 2) ** 2
    return (f / f[0]).clamp(1e-5, 1.0).float()


def training_loss(net: AffordanceNet, batch: dict[str, Tensor], gen: torch.Generator
                  ) -> dict[str, Tensor]:
    """MSE on the normalised map of one batch (keys: xyz, rgb, label, map, geometry tensors,
    sentence, words, words_mask), with text dropout `text_drop`."""
    cfg = net.cfg
    b = batch["xyz"].shape[0]
    keep = torch.rand(b, generator=gen) >= cfg.text_drop
    target = batch["map"]
    noisy = t = None
    if cfg.objective == "diffusion":
        ab = diffusion_schedule(cfg.diffusion_steps).to(target.device)
        t = torch.randint(1, cfg.diffusion_steps + 1, (b,), generator=gen).to(target.device)
        eps = torch.randn(target.shape, generator=gen).to(target.device)
        a = ab[t].view(b, 1, 1)
        noisy = a.sqrt() * target + (1 - a).sqrt() * eps
    pred = net(batch["xyz"], batch["rgb"], batch["geo"], batch["sentence"], batch.get("words"),
               batch.get("words_mask"), batch.get("label"), noisy, t, keep)
    loss = F.mse_loss(pred, target)
    per = ((pred - target) ** 2).mean((0, 1)).detach()
    return {"loss": loss, **{f"mse_{k}": per[k] for k in range(len(JOINTS))}}


@torch.inference_mode()
def predict(net: AffordanceNet, xyz: Tensor, rgb: Tensor, geo: dict[str, Tensor],
            sentence: Tensor, words: Tensor | None = None, words_mask: Tensor | None = None,
            label: Tensor | None = None, text: bool = True, seed: int = 0) -> Tensor:
    """The normalised map (B, N, 6): one forward (regression) or `sample_steps` DDIM steps
    from seeded noise (diffusion, x0 prediction, eta 0). `text=False` is the text-blind map."""
    cfg = net.cfg
    b = xyz.shape[0]
    keep = torch.full((b,), bool(text), dtype=torch.bool)
    if cfg.objective == "regression":
        return net(xyz, rgb, geo, sentence, words, words_mask, label, text_keep=keep)
    ab = diffusion_schedule(cfg.diffusion_steps)
    gen = torch.Generator().manual_seed(seed)
    x = torch.randn((b, xyz.shape[1], len(JOINTS)), generator=gen)
    ts = torch.linspace(cfg.diffusion_steps, 1, cfg.sample_steps).round().long()
    x0 = x
    for i, t in enumerate(ts):
        tt = torch.full((b,), int(t), dtype=torch.long)
        x0 = net(xyz, rgb, geo, sentence, words, words_mask, label, x, tt, keep)
        a_t = ab[t]
        a_prev = ab[ts[i + 1]] if i + 1 < len(ts) else torch.tensor(1.0)
        eps = (x - a_t.sqrt() * x0) / (1 - a_t).sqrt()
        x = a_prev.sqrt() * x0 + (1 - a_prev).sqrt() * eps
    return x0
