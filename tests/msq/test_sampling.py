"""msq.sampling: shapes, padding, determinism, the fixed-token mask, and a tiny overfit."""

from __future__ import annotations

import pytest
import torch

import msq.sampling as sampling
from msq.masking import PAD, mask_tokens
from msq.sampling import counts_tensor, sample
from msq.scales import get_scale_preset
from msq.transformer import Condition, MaskedTransformer, TransformerConfig, masked_loss

SIZES = [8, 8, 8]


def tiny(dropout: float = 0.0, width: int = 32) -> MaskedTransformer:
    torch.manual_seed(0)
    cfg = TransformerConfig(codebook_sizes=SIZES, width=width, depth=2, heads=4, dropout=dropout,
                            text_dim=6)
    return MaskedTransformer(cfg)


def text(batch: int) -> Condition:
    return Condition(text=torch.randn(batch, 6, generator=torch.Generator().manual_seed(2)))


def test_shapes_and_padding() -> None:
    model = tiny()
    lengths = torch.tensor([[3, 5, 6], [1, 2, 3]])
    out = sample(model, text(2), lengths, steps=3, cfg_scale=2.0, top_k=4, seed=0)
    assert [tuple(o.shape) for o in out] == [(2, 3), (2, 5), (2, 6)]
    for s, o in enumerate(out):
        n = lengths[:, s, None]
        real = torch.arange(o.shape[1]) < n
        assert bool(((o >= 0) & (o < SIZES[s]))[real].all())
        assert bool((o[~real] == PAD).all())
    flat = sample(model, text(2), [3, 5, 6], steps=2, seed=0)  # flat lengths broadcast
    assert flat[0].shape == (2, 3)
    six = get_scale_preset("6").token_counts(196)
    assert counts_tensor(six, 6, 4).shape == (4, 6)
    with pytest.raises(ValueError):
        counts_tensor([3, 5], 3, 1)
    with pytest.raises(ValueError):
        sample(model, text(2), [3, 0, 6])


def test_determinism_with_seed() -> None:
    model = tiny()
    a = sample(model, text(2), [3, 5, 6], steps=4, temperature=1.5, cfg_scale=3.0, seed=7)
    b = sample(model, text(2), [3, 5, 6], steps=4, temperature=1.5, cfg_scale=3.0, seed=7)
    c = sample(model, text(2), [3, 5, 6], steps=4, temperature=1.5, cfg_scale=3.0, seed=8)
    assert all(torch.equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(torch.equal(x, y) for x, y in zip(a, c, strict=True))


def test_remask_counts_follow_schedule(monkeypatch) -> None:
    """Each iteration predicts exactly the masked set; its size is ceil(gamma(k/K) n_free)."""
    model = tiny()
    seen: list[torch.Tensor] = []
    fixed_ids = [torch.zeros(1, n, dtype=torch.long) for n in (3, 5, 6)]
    fixed_mask = [torch.zeros(1, n, dtype=torch.bool) for n in (3, 5, 6)]
    fixed_mask[0][0, :2] = True  # 2 fixed tokens -> n_free = 12
    forward = model.forward

    def spy(ids, *args, **kwargs):
        flat = torch.cat(ids, 1)
        is_mask = flat == torch.cat([torch.full((n,), 8) for n in (3, 5, 6)])
        seen.append(is_mask.sum(1))
        assert not bool(is_mask[0, :2].any())  # fixed tokens are never re-masked
        return forward(ids, *args, **kwargs)

    monkeypatch.setattr(model, "forward", spy)
    sample(model, None, [3, 5, 6], steps=5, seed=0, fixed_ids=fixed_ids, fixed_mask=fixed_mask)
    gammas = [sampling.cosine_schedule(k / 5) for k in range(5)]
    expect = [int(torch.ceil(g * 12)) for g in gammas]
    assert [int(x) for x in seen] == expect  # 12, 12, 11, 8, 4


def test_fixed_tokens_are_kept() -> None:
    model = tiny()
    lengths = [3, 5, 6]
    g = torch.Generator().manual_seed(4)
    fixed_ids = [torch.randint(0, 8, (2, n), generator=g) for n in lengths]
    fixed_mask = [torch.rand(2, n, generator=g) < 0.5 for n in lengths]
    out = sample(model, text(2), lengths, steps=5, cfg_scale=2.0, seed=1,
                 fixed_ids=fixed_ids, fixed_mask=fixed_mask)
    for o, fi, fm in zip(out, fixed_ids, fixed_mask, strict=True):
        assert torch.equal(o[fm], fi[fm])
    all_mask = [torch.ones(2, n, dtype=torch.bool) for n in lengths]
    out = sample(model, text(2), lengths, steps=5, seed=1, fixed_ids=fixed_ids,
                 fixed_mask=all_mask)
    assert all(torch.equal(o, fi) for o, fi in zip(out, fixed_ids, strict=True))


def test_tiny_overfit() -> None:
    """Memorise 3 short id sequences, each tied to its own text vector, then sample them back."""
    model = tiny()
    lengths = [2, 3, 4]
    g = torch.Generator().manual_seed(0)
    data = [torch.randint(0, 8, (3, n), generator=g) for n in lengths]
    cond = Condition(text=torch.eye(3, 6) * 3)
    opt = torch.optim.AdamW(model.parameters(), lr=5e-3)
    model.train()
    for _ in range(150):
        masked = mask_tokens(data, SIZES, g)
        loss, _ = masked_loss(model(masked.inputs, cond), data, masked.loss_mask)
        opt.zero_grad()
        loss.backward()
        opt.step()
    out = sample(model, cond, lengths, steps=5, temperature=0.0, seed=0)
    assert all(torch.equal(o, d) for o, d in zip(out, data, strict=True)), float(loss.detach())


@pytest.mark.parametrize("cfg_scale", [1.0, 3.0])
def test_speedups_change_no_id(cfg_scale: float) -> None:
    """Every speed-up, alone and all together, gives the ids of the unoptimised path."""
    lengths = torch.tensor([[3, 5, 6], [2, 4, 5]])
    g = torch.Generator().manual_seed(5)
    fixed_ids = [torch.randint(0, 8, (2, n), generator=g) for n in (3, 5, 6)]
    fixed_mask = [torch.rand(2, n, generator=g) < 0.3 for n in (3, 5, 6)]
    cond = Condition(text=torch.randn(2, 6, generator=g), words=torch.randn(2, 4, 6, generator=g),
                     words_mask=torch.tensor([[True] * 4, [True, True, False, False]]))
    torch.manual_seed(0)
    model = MaskedTransformer(TransformerConfig(codebook_sizes=SIZES, width=32, depth=2, heads=4,
                                                dropout=0.0, text_dim=6))  # with word tokens

    def run(sp: sampling.Speedups, temperature: float = 1.3) -> list[torch.Tensor]:
        return sample(model, cond, lengths, steps=4, temperature=temperature, top_k=5,
                      cfg_scale=cfg_scale, seed=3, fixed_ids=fixed_ids, fixed_mask=fixed_mask,
                      speedups=sp)

    ref = run(sampling.NO_SPEEDUPS)
    assert all(bool((r[0] >= 0).all()) for r in ref)  # sample 0 fills every scale's width
    singles = [sampling.Speedups(**{f: f == name for f in ("cache_condition", "batch_guidance",
                                                          "inference_mode", "masked_rows_only")})
               for name in ("cache_condition", "batch_guidance", "inference_mode",
                            "masked_rows_only")]
    for sp in [*singles, sampling.Speedups()]:
        assert all(torch.equal(a, b) for a, b in zip(run(sp), ref, strict=True)), sp
    greedy = run(sampling.NO_SPEEDUPS, temperature=0.0)
    assert all(torch.equal(a, b) for a, b in
               zip(run(sampling.Speedups(), temperature=0.0), greedy, strict=True))
    # the default path is the all-on one, and it differs from another seed (the test can fail)
    other = sample(model, cond, lengths, steps=4, temperature=1.3, top_k=5, cfg_scale=cfg_scale,
                   seed=4, fixed_ids=fixed_ids, fixed_mask=fixed_mask)
    assert not all(torch.equal(a, b) for a, b in zip(other, ref, strict=True))


def test_guided_logits_batched_equal_separate() -> None:
    """CFG's one 2B forward gives the logits of two separate passes (within float rounding)."""
    model = tiny()
    cond = text(2)
    counts = torch.tensor([[3, 5, 6], [2, 4, 5]])
    ids = [torch.where(torch.arange(n) < counts[:, s, None], torch.randint(0, 9, (2, n)), PAD)
           for s, n in enumerate((3, 5, 6))]
    with torch.inference_mode():
        on = sampling._ConditionTokens(model, cond, 2, True, sampling.Speedups())
        off = sampling._ConditionTokens(model, cond, 2, True, sampling.NO_SPEEDUPS)
        a, b = on.logits(ids, counts, 4.0), off.logits(ids, counts, 4.0)
        plain = model(ids, cond, counts=counts)
    for x, y, p in zip(a, b, plain, strict=True):
        assert torch.allclose(x, y, atol=1e-5, rtol=1e-5)
        assert not torch.allclose(x, p, atol=1e-3)  # guidance does change the logits


def test_bf16_precision_runs_the_transformer_in_bfloat16() -> None:
    """precision="bf16" autocasts the transformer (its feed-forward output is bfloat16, the
    fp32 path's is float32), keeps fixed tokens and gives valid ids; an unknown name is an
    error that lists the choices."""
    model = tiny()
    seen: list[torch.dtype] = []
    hook = model.blocks[0].ff.register_forward_hook(lambda m, i, o: seen.append(o.dtype))
    lengths = torch.tensor([[3, 5, 6]])
    fixed_ids = [torch.full((1, n), 2) for n in (3, 5, 6)]
    fixed_mask = [torch.ones(1, 3, dtype=torch.bool)] + [torch.zeros(1, n, dtype=torch.bool)
                                                          for n in (5, 6)]
    try:
        for precision, dtype in (("fp32", torch.float32), ("bf16", torch.bfloat16)):
            seen.clear()
            out = sample(model, text(1), lengths, steps=3, cfg_scale=2.0, seed=0,
                         fixed_ids=fixed_ids, fixed_mask=fixed_mask, precision=precision)
            assert seen and set(seen) == {dtype}, precision
            assert torch.equal(out[0], fixed_ids[0])
            assert all(bool(((o >= 0) & (o < k)).all()) for o, k in zip(out, SIZES, strict=True))
    finally:
        hook.remove()
    with pytest.raises(ValueError, match=r"precision must be one of \['fp32', 'bf16'\]"):
        sample(model, text(1), lengths, precision="fp16")


def test_bf16_mostly_agrees_with_fp32_on_the_shipped_model() -> None:
    """On the shipped text-to-motion bundle and a real prompt, greedy bf16 decoding picks the
    fp32 path's code for most tokens (measured 393 and 374 of 420 on two runs of the same
    machine, 93.6% and 89.0%: one different early pick changes the context of every later
    step, so the figure moves; a random id would agree 0.1% of the time): the speed-up keeps
    the model's output."""
    from msq.tasks import generate_ids
    from msq.transformer_io import load_generator
    from msq_hsi.paths import CHECKOUT

    gen = load_generator(CHECKOUT / "checkpoints" / "msq-t2m")
    texts = ["a person walks forward and sits down on a chair", "a person walks in a circle"]
    kw = dict(cfg_scale=4.0, temperature=0.0, seed=0)
    a, _ = generate_ids(gen, texts, [196, 196], **kw)
    b, _ = generate_ids(gen, texts, [196, 196], precision="bf16", **kw)
    real = sum(int((x >= 0).sum()) for x in a)
    same = sum(int(((x == y) & (x >= 0)).sum()) for x, y in zip(a, b, strict=True))
    # below 1: the autocast does reach the shipped model (a no-op precision would agree fully)
    assert 0.8 < same / real < 1.0, same / real


def test_redraw_seat_draws_only_what_the_hook_names() -> None:
    """The hook sees the finished ids; the tokens it names are drawn again and every other
    token (and every fixed one, whatever the hook asks) comes back unchanged."""
    model = tiny()
    lengths = [3, 5, 6]
    g = torch.Generator().manual_seed(3)
    fixed_ids = [torch.randint(0, 8, (2, n), generator=g) for n in lengths]
    fixed_mask = [torch.zeros(2, n, dtype=torch.bool) for n in lengths]
    fixed_mask[0][:, :] = True                       # scale 1 fixed (a trajectory, say)
    calls: list[tuple[int, list[torch.Tensor]]] = []

    def hook(ids: list[torch.Tensor], round_: int) -> list[torch.Tensor] | None:
        calls.append((round_, [i.clone() for i in ids]))
        asked = [torch.zeros_like(i, dtype=torch.bool) for i in ids]
        asked[0][:] = True                           # asks for fixed tokens: ignored
        asked[2][0, 2:5] = True                      # three tokens of sample 0, scale 3
        return asked

    base = dict(steps=4, temperature=1.5, seed=11, fixed_ids=fixed_ids, fixed_mask=fixed_mask)
    plain = sample(model, text(2), lengths, **base)
    out = sample(model, text(2), lengths, **base, redraw=hook, redraw_rounds=2)
    assert [r for r, _ in calls] == [0, 1]
    first = calls[0][1]
    assert all(torch.equal(a, b) for a, b in zip(first, plain, strict=True))  # round 0 = plain
    assert torch.equal(out[0], fixed_ids[0]) and torch.equal(out[1], first[1])
    keep = torch.ones(2, 6, dtype=torch.bool)
    keep[0, 2:5] = False
    assert torch.equal(out[2][keep], first[2][keep])
    assert not torch.equal(out[2][0, 2:5], first[2][0, 2:5])  # drawn again (8 codes, 2 rounds)
    # a hook that asks for nothing ends the rounds and leaves the ids alone
    quiet = sample(model, text(2), lengths, **base, redraw=lambda ids, r: None, redraw_rounds=3)
    assert all(torch.equal(a, b) for a, b in zip(quiet, plain, strict=True))
    with pytest.raises(ValueError, match="redraw hook returned 1 masks for 3 scales"):
        sample(model, text(2), lengths, **base, redraw=lambda ids, r: [ids[0] >= 0])


def test_guidance_on_one_condition() -> None:
    """`Condition.guide_keep`: the reference pass keeps those types, so guidance amplifies the
    rest. Keeping every type makes the reference the conditional pass itself (guidance of any
    scale is then no guidance); keeping the text alone guides on the scene, which differs from
    guiding on both."""
    torch.manual_seed(0)
    model = MaskedTransformer(TransformerConfig(codebook_sizes=SIZES, width=32, depth=2, heads=4,
                                                dropout=0.0, text_dim=6, scene_dim=5))
    for p in model.parameters():   # a random model with large weights: every token matters
        p.data += 0.3 * torch.randn_like(p)
    g = torch.Generator().manual_seed(3)
    cond = Condition(text=torch.randn(2, 6, generator=g), scene=torch.randn(2, 4, 5, generator=g))
    plain = sample(model, cond, [3, 5, 6], steps=3, temperature=1.0, cfg_scale=1.0, seed=4)
    everything = Condition(text=cond.text, scene=cond.scene, guide_keep=("text", "scene"))
    same = sample(model, everything, [3, 5, 6], steps=3, temperature=1.0, cfg_scale=6.0, seed=4)
    assert all(torch.equal(a, b) for a, b in zip(plain, same, strict=True))
    both = sample(model, cond, [3, 5, 6], steps=3, temperature=1.0, cfg_scale=6.0, seed=4)
    scene_only = Condition(text=cond.text, scene=cond.scene, guide_keep=("text",))
    on_scene = sample(model, scene_only, [3, 5, 6], steps=3, temperature=1.0, cfg_scale=6.0,
                      seed=4)
    assert any(not torch.equal(a, b) for a, b in zip(both, on_scene, strict=True))
    with pytest.raises(ValueError, match=r"guide_keep=\['words'\]"):
        sample(model, Condition(text=cond.text, guide_keep=("words",)), [3, 5, 6], cfg_scale=2.0)
