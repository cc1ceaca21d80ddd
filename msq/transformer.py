"""The masked transformer of stage 2 (DESIGN.md "Token layout and the masked transformer").

One bidirectional transformer over

    [null | condition tokens | scale-1 ids | scale-2 ids | ... | scale-S ids]

- motion token (s, k) = token_emb_s(id) + scale_emb(s) + time_emb(t), where t = (k + 0.5) * n / n_s
  is the token's centre in latent steps of the window (n = latent steps, n_s = the sample's
  token count of scale s), so the scales line up in physical time. time_emb is sinusoidal in the
  continuous t, or a learned table read by linear interpolation (`position: learned`).
- condition tokens = projection of their features + a type embedding: text sentence (1 token),
  text words (L tokens), scene (N tokens of `scene_dim`), source motion (its ids embedded like
  motion tokens, for editing). A learned null token always leads the sequence, so a sample whose
  conditions are all dropped (classifier-free guidance) still has a defined, learned context.
- vocab per scale = K_s codes + [MASK] (id K_s) + [PAD] (id K_s + 1); padding (-1 in the ids, or
  positions >= `counts`) is embedded as [PAD] and removed from the keys of every attention layer.
- per-scale output heads give (B, n_s, K_s) logits; `masked_loss` is cross-entropy on masked
  positions only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields

import torch
from torch import Tensor, nn
from torch.nn import functional as F

from msq.masking import real_mask

COND_TYPES = ("null", "text", "word", "scene", "source")


@dataclass
class TransformerConfig:
    """Hydra group `transformer` (configs/transformer/default.yaml)."""

    codebook_sizes: list[int] = field(default_factory=lambda: [1000] * 6)  # K_s per scale
    width: int = 128
    depth: int = 4
    heads: int = 4
    ff_mult: int = 4
    dropout: float = 0.1
    text_dim: int = 384            # width of msq.text embeddings (384 MiniLM, 512 CLIP B/32)
    text_words: bool = True        # also attend to the text's word tokens, not just the sentence
    scene_dim: int = 0             # width of scene condition tokens; 0 = no scene input
    source_motion: bool = False    # accept a source motion's ids as condition (editing)
    position: str = "sinusoidal"   # sinusoidal | learned (table read by linear interpolation)
    max_steps: int = 64            # longest window in latent steps (64 = 256 frames at 4x)
    cond_drop: float = 0.1         # condition dropout probability (classifier-free guidance)

    @classmethod
    def from_dict(cls, data: dict) -> TransformerConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown transformer config keys {sorted(unknown)}")
        return cls(**data)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class Condition:
    """Condition inputs of a batch of B; any field may be None.

    text (B, Dt) sentence embeddings; words (B, L, Dt) word tokens with words_mask (B, L) bool
    (msq.text.TextEncoder.encode gives all three); scene (B, N, Ds) with scene_mask (B, N);
    source: per scale (B, n_s) ids, -1 padded (a source motion's tokens, for editing);
    text_mask (B,) bool: False drops a sample's sentence and word tokens alone (condition
    dropout per condition: text and scene each, for guidance on each). guide_keep: the condition
    types (`COND_TYPES`) that classifier-free guidance's reference pass keeps: () = none (the
    null token alone: guidance on everything), ("text", "word") = guidance on the rest (the
    scene), ("scene",) = guidance on the text.
    """

    text: Tensor | None = None
    words: Tensor | None = None
    words_mask: Tensor | None = None
    scene: Tensor | None = None
    scene_mask: Tensor | None = None
    source: list[Tensor] | None = None
    text_mask: Tensor | None = None
    guide_keep: tuple[str, ...] = ()

    @classmethod
    def from_text(cls, encoded: tuple[Tensor, Tensor, Tensor]) -> Condition:
        sentence, words, mask = encoded
        return cls(text=sentence, words=words, words_mask=mask)

    @property
    def batch_size(self) -> int | None:
        for x in (self.text, self.words, self.scene):
            if x is not None:
                return x.shape[0]
        return self.source[0].shape[0] if self.source else None


def sinusoidal(t: Tensor, dim: int, base: float = 10000.0) -> Tensor:
    """(...,) continuous positions -> (..., dim) sin/cos features (dim even)."""
    freqs = torch.exp(-math.log(base) * torch.arange(0, dim, 2, device=t.device) / dim)
    angles = t.float()[..., None] * freqs
    return torch.cat([angles.sin(), angles.cos()], dim=-1)


class TimeEmbedding(nn.Module):
    """Continuous time t (latent steps, >= 0) -> (..., width)."""

    def __init__(self, width: int, kind: str = "sinusoidal", max_steps: int = 64) -> None:
        super().__init__()
        if kind not in {"sinusoidal", "learned"}:
            raise ValueError(f"position must be 'sinusoidal' or 'learned', got {kind!r}")
        self.kind, self.width, self.max_steps = kind, width, max_steps
        if kind == "learned":  # one row per latent step; fractional times interpolate linearly
            self.table = nn.Parameter(torch.randn(max_steps + 1, width) * 0.02)
        else:
            self.proj = nn.Linear(width, width)

    def forward(self, t: Tensor) -> Tensor:
        if self.kind == "sinusoidal":
            return self.proj(sinusoidal(t, self.width))
        t = t.clamp(0, self.max_steps)
        lo = t.floor().long().clamp(max=self.max_steps - 1)
        frac = (t - lo).unsqueeze(-1)
        return self.table[lo] * (1 - frac) + self.table[lo + 1] * frac


class Attention(nn.Module):
    def __init__(self, width: int, heads: int, dropout: float) -> None:
        super().__init__()
        if width % heads:
            raise ValueError(f"width {width} is not divisible by heads {heads}")
        self.heads, self.dropout = heads, dropout
        self.qkv = nn.Linear(width, 3 * width, bias=False)
        self.out = nn.Linear(width, width)

    def forward(self, x: Tensor, key_mask: Tensor) -> Tensor:
        """x (B, N, W); key_mask (B, N) bool True = attendable -> (B, N, W)."""
        b, n, w = x.shape
        q, k, v = self.qkv(x).view(b, n, 3, self.heads, w // self.heads).permute(2, 0, 3, 1, 4)
        y = F.scaled_dot_product_attention(
            q, k, v, attn_mask=key_mask[:, None, None, :],
            dropout_p=self.dropout if self.training else 0.0)
        return self.out(y.transpose(1, 2).reshape(b, n, w))


class Block(nn.Module):
    """Pre-norm transformer block."""

    def __init__(self, width: int, heads: int, ff_mult: int, dropout: float) -> None:
        super().__init__()
        self.norm1, self.norm2 = nn.LayerNorm(width), nn.LayerNorm(width)
        self.attn = Attention(width, heads, dropout)
        self.ff = nn.Sequential(nn.Linear(width, ff_mult * width), nn.GELU(), nn.Dropout(dropout),
                                nn.Linear(ff_mult * width, width))
        self.drop = nn.Dropout(dropout)

    def forward(self, x: Tensor, key_mask: Tensor) -> Tensor:
        x = x + self.drop(self.attn(self.norm1(x), key_mask))
        return x + self.drop(self.ff(self.norm2(x)))


class MaskedTransformer(nn.Module):
    """Bidirectional masked-token model over the multi-scale ids. See the module docstring."""

    def __init__(self, config: TransformerConfig | None = None) -> None:
        super().__init__()
        self.config = c = config or TransformerConfig()
        self.codebook_sizes = [int(k) for k in c.codebook_sizes]
        w = c.width
        # vocab K_s + 2: [MASK] = K_s, [PAD] = K_s + 1
        self.token_emb = nn.ModuleList(nn.Embedding(k + 2, w) for k in self.codebook_sizes)
        self.scale_emb = nn.Embedding(self.num_scales, w)
        self.time_emb = TimeEmbedding(w, c.position, c.max_steps)
        self.type_emb = nn.Embedding(len(COND_TYPES), w)
        self.null = nn.Parameter(torch.randn(1, 1, w) * 0.02)
        self.text_proj = nn.Linear(c.text_dim, w)
        self.word_proj = nn.Linear(c.text_dim, w) if c.text_words else None
        self.scene_proj = nn.Linear(c.scene_dim, w) if c.scene_dim > 0 else None
        self.blocks = nn.ModuleList(Block(w, c.heads, c.ff_mult, c.dropout) for _ in range(c.depth))
        self.norm = nn.LayerNorm(w)
        self.heads = nn.ModuleList(nn.Linear(w, k) for k in self.codebook_sizes)
        self.apply(self._init)

    @staticmethod
    def _init(m: nn.Module) -> None:
        if isinstance(m, nn.Linear):
            nn.init.trunc_normal_(m.weight, std=0.02)
            if m.bias is not None:
                nn.init.zeros_(m.bias)
        elif isinstance(m, nn.Embedding):
            nn.init.trunc_normal_(m.weight, std=0.02)

    @property
    def num_scales(self) -> int:
        return len(self.codebook_sizes)

    @property
    def mask_ids(self) -> list[int]:
        """The [MASK] id of each scale (= K_s)."""
        return list(self.codebook_sizes)

    def num_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    # ---- embedding ---------------------------------------------------------------------------

    def _type(self, kind: str, ref: Tensor) -> Tensor:
        return self.type_emb.weight[COND_TYPES.index(kind)].to(ref.dtype)

    def embed_motion(self, ids: Sequence[Tensor], real: Sequence[Tensor]) -> Tensor:
        """ids per scale (B, n_s) (ids in [0, K_s] or anything where `real` is False), real per
        scale (B, n_s) bool -> (B, sum n_s, W)."""
        if len(ids) != self.num_scales:
            raise ValueError(f"expected ids for {self.num_scales} scales, got {len(ids)}")
        counts = torch.stack([r.sum(1) for r in real], 1)                 # (B, S)
        n = counts.max(1).values.clamp(min=1)                              # (B,) latent steps
        if int(n.max()) > self.config.max_steps:
            raise ValueError(f"a window of {int(n.max())} latent steps is longer than the "
                             f"model's max_steps={self.config.max_steps}")
        out = []
        for s, (t, r) in enumerate(zip(ids, real, strict=True)):
            k = self.codebook_sizes[s]
            if bool(((t < 0) | (t > k))[r].any()):
                raise ValueError(f"scale {s}: ids must lie in [0, {k}] ({k} = [MASK])")
            x = self.token_emb[s](torch.where(r, t, torch.full_like(t, k + 1)))
            pos = torch.arange(t.shape[1], device=t.device)
            time = (pos + 0.5) * n[:, None] / counts[:, s, None].clamp(min=1)  # (B, n_s)
            time = torch.where(r, time, torch.zeros_like(time))
            out.append(x + self.scale_emb.weight[s] + self.time_emb(time))
        return torch.cat(out, 1)

    def encode_condition(self, cond: Condition | None, batch: int,
                         keep: Tensor | None = None) -> tuple[Tensor, Tensor]:
        """Condition -> tokens (B, C, W) and their key mask (B, C). `keep` (B,) bool: False drops
        a sample's conditions (all but the null token), for classifier-free guidance. Computed
        once per sampling run, not once per iteration."""
        toks, mask, _ = self.encode_condition_typed(cond, batch, keep)
        return toks, mask

    def encode_condition_typed(self, cond: Condition | None, batch: int,
                               keep: Tensor | None = None) -> tuple[Tensor, Tensor, Tensor]:
        """`encode_condition` plus each token's type (C,) (an index into `COND_TYPES`)."""
        dev = self.null.device
        toks = [self.null.expand(batch, 1, -1)]
        masks = [torch.ones(batch, 1, dtype=torch.bool, device=dev)]
        types = [0]
        cond = cond or Condition()
        said = (torch.ones(batch, dtype=torch.bool, device=dev) if cond.text_mask is None
                else cond.text_mask.bool().to(dev))
        if cond.text is not None:
            toks.append((self.text_proj(cond.text) + self._type("text", cond.text))[:, None])
            masks.append(said[:, None])
            types.append(1)
        if cond.words is not None and self.word_proj is not None:
            m = cond.words_mask
            toks.append(self.word_proj(cond.words) + self._type("word", cond.words))
            masks.append((m.bool() if m is not None else torch.ones(
                cond.words.shape[:2], dtype=torch.bool, device=dev)) & said[:, None])
            types += [2] * cond.words.shape[1]
        if cond.scene is not None:
            if self.scene_proj is None:
                raise ValueError("this model has no scene input (scene_dim = 0)")
            m = cond.scene_mask
            toks.append(self.scene_proj(cond.scene) + self._type("scene", cond.scene))
            masks.append(m.bool() if m is not None else torch.ones(cond.scene.shape[:2],
                                                                   dtype=torch.bool, device=dev))
            types += [3] * cond.scene.shape[1]
        if cond.source is not None:
            if not self.config.source_motion:
                raise ValueError("this model takes no source motion (source_motion = false)")
            real = real_mask(cond.source)
            toks.append(self.embed_motion(cond.source, real) + self.type_emb.weight[4])
            masks.append(torch.cat(real, 1))
            types += [4] * int(sum(r.shape[1] for r in real))
        mask = torch.cat(masks, 1)
        if keep is not None:
            mask = mask & keep[:, None].to(dev)
            mask[:, 0] = True  # the null token stays
        return torch.cat(toks, 1), mask, torch.tensor(types, device=dev)

    # ---- forward -----------------------------------------------------------------------------

    def forward(self, ids: Sequence[Tensor], cond: Condition | None = None, *,
                counts: Tensor | None = None, keep: Tensor | None = None,
                cond_tokens: tuple[Tensor, Tensor] | None = None) -> list[Tensor]:
        """ids: per scale (B, n_s) LongTensor: codes, [MASK] (= K_s) or -1 padding; `counts`
        (B, S) overrides where the padding is (positions >= counts are padding whatever their
        ids). cond/keep: see `encode_condition`; or `cond_tokens` precomputed by it.
        Returns per scale logits (B, n_s, K_s)."""
        batch = ids[0].shape[0]
        real = real_mask(ids, counts)
        motion = self.embed_motion(ids, real)                               # (B, M, W)
        ctoks, cmask = cond_tokens if cond_tokens is not None else \
            self.encode_condition(cond, batch, keep)
        x = torch.cat([ctoks.to(motion.dtype), motion], 1)
        key_mask = torch.cat([cmask, torch.cat(real, 1)], 1)
        for block in self.blocks:
            x = block(x, key_mask)
        x = self.norm(x[:, ctoks.shape[1]:])
        out, start = [], 0
        for s, t in enumerate(ids):
            out.append(self.heads[s](x[:, start:start + t.shape[1]]))
            start += t.shape[1]
        return out


def masked_loss(logits: Sequence[Tensor], targets: Sequence[Tensor], loss_mask: Sequence[Tensor]
                ) -> tuple[Tensor, list[Tensor]]:
    """Cross-entropy on masked positions only.

    logits per scale (B, n_s, K_s); targets per scale (B, n_s) true ids; loss_mask (B, n_s) bool.
    Returns (mean over all masked tokens of all scales, per-scale means (nan where a scale has no
    masked token)).
    """
    total = logits[0].new_zeros(())
    count = 0
    per_scale = []
    for lg, tg, m in zip(logits, targets, loss_mask, strict=True):
        n = int(m.sum())
        if n == 0:
            per_scale.append(lg.new_tensor(float("nan")))
            continue
        ce = F.cross_entropy(lg[m], tg[m], reduction="sum")
        per_scale.append(ce.detach() / n)
        total = total + ce
        count += n
    return total / max(count, 1), per_scale


def training_loss(model: MaskedTransformer, ids: Sequence[Tensor], cond: Condition | None,
                  generator: torch.Generator | None = None, counts: Tensor | None = None
                  ) -> tuple[Tensor, list[Tensor]]:
    """One training objective evaluation: cosine-ratio masking with BERT-style corruption,
    condition dropout (`config.cond_drop`), cross-entropy on the masked positions.
    ids per scale (B, n_s), -1 padded. Returns `masked_loss`'s (loss, per-scale losses)."""
    from msq.masking import condition_keep, mask_tokens

    masked = mask_tokens(ids, model.codebook_sizes, generator, counts=counts)
    keep = condition_keep(ids[0].shape[0], model.config.cond_drop, generator, ids[0].device)
    logits = model(masked.inputs, cond, counts=counts, keep=keep)
    return masked_loss(logits, ids, masked.loss_mask)


def transformer_config(overrides: Sequence[str] = ()) -> TransformerConfig:
    """`configs/transformer/default.yaml` with hydra overrides (`transformer.width=128`, ...)."""
    from msq.config import compose

    @dataclass
    class _Group:
        transformer: TransformerConfig = field(default_factory=TransformerConfig)

    return compose("transformer/default", overrides, _Group).transformer
