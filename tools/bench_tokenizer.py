"""Benchmark the MSQ tokenizer: encode / decode motions/s at batch 1 and 64 (196 frames),
training windows/s, 1 vs 2 DDP processes (CPU, gloo), peak memory.

    python tools/bench_tokenizer.py [--checkpoint checkpoints/msq-h3d263] [--quick]

Timings are the best of a few repeats after a warm-up (tools/benchlib.best_of). The DDP rows run
`torchrun --standalone` on a small random corpus for a fixed number of steps and read the
windows/s the trainer logs (all processes together).
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tools"))

from benchlib import best_of, print_table  # noqa: E402

from msq.motion import Motion  # noqa: E402
from msq.tokenizer import MSQTokenizer  # noqa: E402


def _model(checkpoint: str | None, representation: str) -> MSQTokenizer:
    if checkpoint:
        return MSQTokenizer.from_pretrained(checkpoint)
    return MSQTokenizer(representation=representation).eval()


def bench_codec(model: MSQTokenizer, batch: int, frames: int = 196) -> tuple[float, float]:
    x = model.mean + model.std * torch.randn(batch, frames, model.dim,
                                             generator=torch.Generator().manual_seed(0))
    ids = model.encode(x)
    t_enc = best_of(lambda: model.encode(x), 3)
    t_dec = best_of(lambda: model.decode(ids), 3)
    return batch / t_enc, batch / t_dec


def bench_train_step(model: MSQTokenizer, batch: int = 32, window: int = 64) -> float:
    model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=1e-4)
    x = model.mean + model.std * torch.randn(batch, window, model.dim)

    def step() -> None:
        loss = model(x).loss
        opt.zero_grad()
        loss.backward()
        opt.step()

    t = best_of(step, 3)
    model.eval()
    return batch / t


def bench_ddp(nproc: int, representation: str, steps: int) -> float:
    """Windows/s of all `nproc` CPU processes together (one thread each), from metrics.csv."""
    with tempfile.TemporaryDirectory() as tmp:
        corpus = Path(tmp) / "corpus"
        corpus.mkdir()
        rng = np.random.default_rng(0)
        for i in range(8):
            j = np.cumsum(rng.normal(scale=0.01, size=(300, 22, 3)), 0) + np.array([0, 0, 1.0])
            Motion(j.astype(np.float32), 30.0).save(corpus / f"seed_{i:06d}.npz")
        env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(REPO))
        cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone",
               f"--nproc_per_node={nproc}", "-m", "msq.train.train_tokenizer", f"data={corpus}",
               "heldout=null", "cmu=null", f"representation={representation}",
               f"out={tmp}/run", f"steps={steps}", "batch_size=16", "log_every=5",
               "save_every=100000", "progress=false", "threads=1"]
        subprocess.run(cmd, cwd=REPO, env=env, check=True, capture_output=True)
        with open(Path(tmp) / "run" / "metrics.csv") as fh:
            rows = list(csv.DictReader(fh))
        # skip the first log interval (start-up)
        return float(np.median([float(r["windows_per_s"]) for r in rows[1:]] or [0.0]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--representation", default="h3d263")
    ap.add_argument("--quick", action="store_true", help="fewer DDP steps")
    args = ap.parse_args()
    model = _model(args.checkpoint, args.representation)
    rows = []
    for b in (1, 64):
        enc, dec = bench_codec(model, b)
        rows.append([f"encode, batch {b}, 196 frames", f"{enc:.1f} motions/s"])
        rows.append([f"decode, batch {b}, 196 frames", f"{dec:.1f} motions/s"])
    rows.append(["train step, batch 32 x 64 frames (all threads)",
                 f"{bench_train_step(model):.0f} windows/s"])
    steps = 20 if args.quick else 60
    rep = model.config.representation
    for n in (1, 2):
        rows.append([f"train, DDP {n} process(es) x 1 thread, batch 16 each",
                     f"{bench_ddp(n, rep, steps):.0f} windows/s"])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rows.append(["peak memory (this process)", f"{peak:.0f} MiB"])
    print_table(f"MSQ tokenizer ({rep}, {model.num_parameters()} parameters, "
                f"{model.num_scales} scales)", ["what", "figure"], rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
