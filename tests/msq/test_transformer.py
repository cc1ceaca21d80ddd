"""msq.transformer and msq.masking: shapes, padding, loss, schedule, condition handling."""

from __future__ import annotations

import math

import pytest
import torch

from msq.masking import PAD, condition_keep, cosine_schedule, mask_tokens
from msq.transformer import (
    Condition,
    MaskedTransformer,
    TransformerConfig,
    masked_loss,
    transformer_config,
)

SIZES = [16, 20, 24]
COUNTS = [4, 6, 8]


def tiny(**kw) -> MaskedTransformer:
    cfg = TransformerConfig(codebook_sizes=SIZES, width=32, depth=2, heads=4, dropout=0.0,
                            text_dim=12, scene_dim=7, source_motion=True, **kw)
    torch.manual_seed(0)
    return MaskedTransformer(cfg).eval()


def random_ids(batch: int, counts=COUNTS, seed: int = 0) -> list[torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return [torch.randint(0, k, (batch, n), generator=g)
            for k, n in zip(SIZES, counts, strict=True)]


def cond(batch: int) -> Condition:
    g = torch.Generator().manual_seed(1)
    words_mask = torch.ones(batch, 5, dtype=torch.bool)
    words_mask[0, 3:] = False
    return Condition(text=torch.randn(batch, 12, generator=g),
                     words=torch.randn(batch, 5, 12, generator=g), words_mask=words_mask,
                     scene=torch.randn(batch, 9, 7, generator=g))


def test_default_config_and_yaml() -> None:
    cfg = transformer_config()
    assert cfg == TransformerConfig()
    assert (cfg.width, cfg.depth, cfg.heads) == (128, 4, 4)
    assert transformer_config(["transformer.depth=2"]).depth == 2
    model = MaskedTransformer(TransformerConfig(codebook_sizes=[10, 10]))
    assert model.mask_ids == [10, 10]


@pytest.mark.parametrize("position", ["sinusoidal", "learned"])
def test_shapes(position: str) -> None:
    model = tiny(position=position)
    out = model(random_ids(3), cond(3))
    assert [tuple(o.shape) for o in out] == [(3, n, k) for n, k in zip(COUNTS, SIZES, strict=True)]
    assert all(torch.isfinite(o).all() for o in out)
    src = random_ids(3, seed=5)
    out = model(random_ids(3), Condition(source=src))  # source motion as condition
    assert out[0].shape == (3, 4, 16)


@pytest.mark.parametrize("position", ["sinusoidal", "learned"])
def test_padded_ids_do_not_change_real_outputs(position: str) -> None:
    model = tiny(position=position)
    ids = random_ids(2)
    counts = torch.tensor([[4, 6, 8], [2, 3, 4]])  # second sample: half length
    c = cond(2)
    ref = model(ids, c, counts=counts)
    other = [t.clone() for t in ids]
    for s, t in enumerate(other):
        t[1, counts[1, s]:] = (t[1, counts[1, s]:] + 3) % SIZES[s]  # change only padded ids
    c2 = cond(2)
    c2.words[0, 3:] += 100.0  # and the padded word tokens of sample 0
    out = model(other, c2, counts=counts)
    for s, (a, b) in enumerate(zip(ref, out, strict=True)):
        n = counts[1, s]
        assert torch.equal(a[1, :n], b[1, :n])
        assert torch.equal(a[0], b[0])
    # -1 padding is the same as counts
    minus = [torch.where(torch.arange(t.shape[1]) < counts[:, s, None], t, PAD)
             for s, t in enumerate(ids)]
    out = model(minus, c)
    assert all(torch.equal(a[1, :counts[1, s]], b[1, :counts[1, s]])
               for s, (a, b) in enumerate(zip(ref, out, strict=True)))


def test_condition_dropout_changes_output_and_keeps_null() -> None:
    model = tiny()
    ids = random_ids(2)
    c = cond(2)
    full = model(ids, c)
    dropped = model(ids, c, keep=torch.tensor([True, False]))
    assert torch.equal(full[0][0], dropped[0][0])
    assert not torch.allclose(full[0][1], dropped[0][1])
    none = model(ids, None)  # unconditional = only the null token: same as all dropped
    assert torch.allclose(none[0][1], dropped[0][1], atol=1e-5)


def test_errors() -> None:
    model = tiny()
    with pytest.raises(ValueError, match="scales"):
        model(random_ids(1)[:2])
    bad = random_ids(1)
    bad[0][0, 0] = 99
    with pytest.raises(ValueError, match="ids must lie"):
        model(bad)
    with pytest.raises(ValueError, match="max_steps"):
        model(random_ids(1, counts=[4, 6, 80]))
    with pytest.raises(ValueError, match="scene"):
        MaskedTransformer(TransformerConfig(codebook_sizes=[8], width=32, text_dim=12)).forward(
            [torch.zeros(1, 3, dtype=torch.long)], Condition(scene=torch.zeros(1, 2, 7)))


def test_cosine_schedule() -> None:
    assert float(cosine_schedule(0.0)) == 1.0
    assert float(cosine_schedule(1.0)) == 0.0  # exactly: the sampler's last step masks none
    assert abs(float(cosine_schedule(0.5)) - math.cos(math.pi / 4)) < 1e-12
    vals = cosine_schedule(torch.linspace(0, 1, 11))
    assert bool((vals[1:] <= vals[:-1]).all())


def test_mask_tokens_counts_and_corruption() -> None:
    batch = 400
    counts = torch.tensor([[4, 6, 8]] * batch)
    counts[::2] = torch.tensor([2, 3, 4])
    ids = random_ids(batch)
    ids = [torch.where(torch.arange(t.shape[1]) < counts[:, s, None], t, PAD)
           for s, t in enumerate(ids)]
    g = torch.Generator().manual_seed(0)
    ratio = torch.full((batch,), 0.5)
    out = mask_tokens(ids, SIZES, g, ratio=ratio)
    sel = torch.cat(out.loss_mask, 1)
    n = counts.sum(1)
    assert torch.equal(sel.sum(1), torch.ceil(0.5 * n).long())
    inp, tgt = torch.cat(out.inputs, 1), torch.cat(ids, 1)
    assert torch.equal(inp[~sel], tgt[~sel])  # unselected (and padding) untouched
    mask_id = torch.cat([torch.full((n,), k) for n, k in zip(COUNTS, SIZES, strict=True)])
    is_mask = inp == mask_id
    assert not bool(is_mask[~sel].any())
    frac_mask = is_mask[sel].float().mean()
    frac_same = (inp == tgt)[sel].float().mean()  # 10% unchanged + chance hits of random ids
    assert 0.75 < frac_mask < 0.85 and 0.08 < frac_same < 0.16
    again = mask_tokens(ids, SIZES, torch.Generator().manual_seed(0), ratio=ratio)
    assert all(torch.equal(a, b) for a, b in zip(out.inputs, again.inputs, strict=True))
    drawn = mask_tokens(ids, SIZES, g)  # drawn ratios: at least one masked token each
    assert bool((torch.cat(drawn.loss_mask, 1).sum(1) >= 1).all())
    keep = condition_keep(10000, 0.1, torch.Generator().manual_seed(0))
    assert 0.08 < 1 - keep.float().mean() < 0.12


def test_loss_only_on_masked_positions() -> None:
    model = tiny()
    ids = random_ids(2)
    masked = mask_tokens(ids, SIZES, torch.Generator().manual_seed(3),
                         ratio=torch.tensor([0.4, 0.4]))
    logits = model(masked.inputs, cond(2))
    loss, per_scale = masked_loss(logits, ids, masked.loss_mask)
    # changing the targets at unmasked positions does not change the loss
    other = [torch.where(m, t, (t + 1) % k) for t, m, k in
             zip(ids, masked.loss_mask, SIZES, strict=True)]
    assert torch.equal(loss, masked_loss(logits, other, masked.loss_mask)[0])
    # loss gradient reaches logits only at masked positions
    leaf = [lg.detach().requires_grad_() for lg in logits]
    masked_loss(leaf, ids, masked.loss_mask)[0].backward()
    for lg, m in zip(leaf, masked.loss_mask, strict=True):
        assert bool((lg.grad[~m] == 0).all())
    assert len(per_scale) == 3 and torch.isfinite(loss)
