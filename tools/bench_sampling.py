"""Text-to-motion sampling speed: one 196-frame sample with K iterations at batch 1 (text
encoding included and excluded), throughput at batch 32, cfg 1 and cfg 4, each exact speed-up of
msq.sampling (all on, all off, all on but one), tokens and FLOPs per forward (analytic and
torch.utils.flop_counter), decode time (tokenizer decode + joints), the bf16 precision (speed
and how many greedy ids it shares with fp32) and peak memory.

    python tools/bench_sampling.py [--checkpoint DIR] [--quick] [--threads 2] [--width W --depth D]

Without a checkpoint folder (a `msq.transformer_io` bundle, default checkpoints/msq-t2m) it
builds the configs/transformer/default.yaml model with random weights (the speed of a trained
model of that size is the same) and decodes with checkpoints/msq-h3d263.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import print_table  # noqa: E402

from msq.sampling import NO_SPEEDUPS, Speedups, sample  # noqa: E402
from msq.tokenizer import MSQTokenizer  # noqa: E402
from msq.transformer import Condition, MaskedTransformer, transformer_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
PROMPT = "a person walks forward, turns around and sits down on a chair"
FRAMES = 196


CPU_S: list[float] = []  # process CPU time of the last `median_time`, read by `fmt`


def median_time(fn: Callable[[], object], repeats: int) -> float:
    """Median wall time (s) of `repeats` calls after one warm-up call; the median process CPU
    time goes to CPU_S (on a loaded machine it is steadier than the wall time)."""
    fn()
    times, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    CPU_S[:] = [statistics.median(cpu)]
    return statistics.median(times)


def fmt(label: str, t: float, batch: int) -> list[object]:
    return [label, f"{t:.3f}", f"{batch / t:.1f}", f"{CPU_S[0]:.3f}", f"{peak_rss_mb():.0f}"]


def analytic_flops(model: MaskedTransformer, cond_len: int, counts: list[int], batch: int
                   ) -> int:
    """Matmul FLOPs (2 per multiply-add) of one forward with precomputed condition tokens:
    per block qkv 6NW^2, attention scores and values 4N^2W, output 2NW^2, MLP 4fNW^2; the
    sinusoidal time projection 2MW^2 and the heads 2 sum_s n_s W K_s."""
    c = model.config
    w, m = c.width, sum(counts)
    n = cond_len + m
    block = 6 * n * w * w + 4 * n * n * w + 2 * n * w * w + 4 * c.ff_mult * n * w * w
    time_proj = 2 * m * w * w if c.position == "sinusoidal" else 0
    heads = sum(2 * k * w * ks for k, ks in zip(counts, model.codebook_sizes, strict=True))
    return batch * (c.depth * block + time_proj + heads)


def counted_flops(model: MaskedTransformer, cond: Condition, counts: list[int]) -> int:
    batch = cond.batch_size or 1
    ids = [torch.full((batch, k), m) for k, m in zip(counts, model.mask_ids, strict=True)]
    with torch.inference_mode():
        ctoks = model.encode_condition(cond, batch)
        with FlopCounterMode(display=False) as fc:
            model(ids, cond_tokens=ctoks)
    return fc.get_total_flops()


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def load(args: argparse.Namespace) -> tuple[MaskedTransformer, MSQTokenizer, str]:
    ckpt = Path(args.checkpoint)
    if (ckpt / "config.json").is_file():
        from msq.transformer_io import load_generator

        gen = load_generator(ckpt)
        return gen.transformer.eval(), gen.tokenizer, f"checkpoint {ckpt}"
    over = [f"transformer.{k}={getattr(args, k)}" for k in ("width", "depth", "heads")
            if getattr(args, k)]
    model = MaskedTransformer(transformer_config(over)).eval()
    tok = MSQTokenizer.from_pretrained(ROOT / "checkpoints" / "msq-h3d263")
    c = model.config
    return model, tok, (f"RANDOM weights: no {ckpt}; configs/transformer/default.yaml "
                        f"{' '.join(over)} (width {c.width}, depth {c.depth}, heads {c.heads}); "
                        "decoder checkpoints/msq-h3d263")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--checkpoint", default=str(ROOT / "checkpoints" / "msq-t2m"))
    p.add_argument("--quick", action="store_true", help="fewer repeats, no ablation at batch 32")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--steps", type=int, default=5)
    for name in ("width", "depth", "heads"):
        p.add_argument(f"--{name}", type=int, default=None)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    model, tok, source = load(args)
    from msq.text import TextEncoder

    enc = TextEncoder()
    counts = tok.preset.token_counts(FRAMES)
    rep1, rep32 = (3, 1) if args.quick else (7, 3)
    text1 = enc.encode([PROMPT])
    cond1 = Condition.from_text(text1)
    cond32 = Condition.from_text(tuple(t.expand(32, *t.shape[1:]).contiguous() for t in text1))
    k = args.steps
    rows: list[list[object]] = []

    def t2m(cond: Condition, w: float, sp: Speedups | None = None, precision: str = "fp32",
            temperature: float = 1.0) -> list[torch.Tensor]:
        return sample(model, cond, counts, k, cfg_scale=w, seed=0, speedups=sp,
                      precision=precision, temperature=temperature)

    for w in (1.0, 4.0):
        def with_text(w: float = w) -> object:
            enc.clear_cache()
            return t2m(Condition.from_text(enc.encode([PROMPT])), w)

        t = median_time(with_text, rep1)
        rows.append(fmt(f"batch 1, cfg {w:g}, text encoding included", t, 1))
        t = median_time(lambda w=w: t2m(cond1, w), rep1)
        rows.append(fmt(f"batch 1, cfg {w:g}, text encoding excluded", t, 1))
    for w in (1.0, 4.0):
        t = median_time(lambda w=w: t2m(cond32, w), rep32)
        rows.append(fmt(f"batch 32, cfg {w:g}", t, 32))
    t = median_time(lambda: t2m(cond1, 4.0, precision="bf16"), rep1)
    rows.append(fmt("bf16: batch 1, cfg 4, text encoding excluded", t, 1))
    for w in (1.0, 4.0):
        t = median_time(lambda w=w: t2m(cond32, w, precision="bf16"), rep32)
        rows.append(fmt(f"bf16: batch 32, cfg {w:g}", t, 32))
    greedy = [t2m(cond32, 4.0, precision=p, temperature=0.0) for p in ("fp32", "bf16")]
    agree = sum(int((a == b).sum()) for a, b in zip(*greedy, strict=True)) / sum(
        a.numel() for a in greedy[0])
    names = [f.name for f in dataclasses.fields(Speedups)]
    variants = [("all speed-ups off", NO_SPEEDUPS), ("all on", Speedups())] + [
        (f"all on but {n}", dataclasses.replace(Speedups(), **{n: False})) for n in names]
    batches = [(1, cond1, rep1)] if args.quick else [(1, cond1, rep1), (32, cond32, rep32)]
    for b, cond, rep in batches:
        for label, sp in variants:
            t = median_time(lambda c=cond, s=sp: t2m(c, 4.0, s), rep)
            rows.append(fmt(f"ablation batch {b}, cfg 4: {label}", t, b))
    ids = t2m(cond1, 4.0)

    def decode() -> object:
        feats = tok.decode(ids, lengths=[FRAMES])
        return tok.representation.decode(feats[0].numpy())

    t = median_time(decode, rep1)
    rows.append(fmt("decode 1 (tokenizer decode + joints)", t, 1))
    ids32 = t2m(cond32, 1.0)
    t = median_time(lambda: tok.decode(ids32, lengths=[FRAMES] * 32), rep32)
    rows.append(fmt("decode 32 (tokenizer decode only)", t, 32))

    cond_len = 1 + 1 + int(text1[2].sum())  # null + sentence + word tokens
    print(f"model: {source}; {model.num_parameters() / 1e6:.2f} M parameters; K = {k}")
    print(f"tokens per forward: {cond_len} condition + {sum(counts)} motion {counts} = "
          f"{cond_len + sum(counts)} (cfg > 1: twice that, one forward of 2B)")
    fl, fc = analytic_flops(model, cond_len, counts, 1), counted_flops(model, cond1, counts)
    attn = 4 * (cond_len + sum(counts)) ** 2 * model.config.width * model.config.depth
    # FlopCounterMode does not count torch 2.x's CPU flash-attention kernel: compare without it
    print(f"FLOPs per forward, batch 1: analytic {fl / 1e9:.3f} G ({(fl - attn) / 1e9:.3f} G "
          f"without the attention scores/values), FlopCounterMode {fc / 1e9:.3f} G; "
          f"per sample cfg 1: {k * fl / 1e9:.2f} G, cfg 4: "
          f"{2 * k * fl / 1e9:.2f} G")
    print(f"bf16 vs fp32, greedy (temperature 0), cfg 4: {100 * agree:.1f}% of ids equal")
    uptime = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"load: {uptime}\n")
    print_table(f"t2m sampling, {FRAMES} frames, K = {k} (median of {rep1} runs at batch 1, "
                f"{rep32} at batch 32)",
                ["case", "median wall (s)", "motions/s", "median CPU (s)", "peak RSS (MB)"], rows)


if __name__ == "__main__":
    main()
