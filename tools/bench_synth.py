"""Throughput of `hsi synth`: accepted samples per minute with 1 and 2 worker processes on two
cores, the CPU seconds per sample, and the time for 10,000 accepted samples (extrapolated, or
measured with --full). The 1- and 2-worker outputs are also compared file by file.

    python tools/bench_synth.py                  # 40 scenes x 20 samples per worker count
    python tools/bench_synth.py --full           # also a real 10,000-sample run on 2 workers

The process is pinned to two cores (when the machine has more) so the figures mean "2 cores";
on a shared machine wall times include others' load (the load average is printed), CPU seconds
per sample do not.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsi.synth.config import synth_config
from hsi.synth.dataset import file_hashes, generate
from tools.benchlib import print_table  # noqa: E402

TARGET = 10_000


def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def run(out: Path, workers: int, n_scenes: int, per_scene: int, seed: int) -> dict:
    cfg = synth_config([f"out={out}", f"workers={workers}", f"n_scenes={n_scenes}",
                        f"per_scene={per_scene}", f"seed={seed}", "progress=false"])
    cpu0, t0 = _cpu(), time.perf_counter()
    stats = generate(cfg)
    wall, cpu = time.perf_counter() - t0, _cpu() - cpu0
    n = stats["samples"]
    return {"workers": workers, "scenes": n_scenes, "samples": n, "wall": wall, "cpu": cpu,
            "per_min": 60 * n / wall, "cpu_per_sample": cpu / max(n, 1),
            "accepted": stats["accepted"]}


def _row(r: dict, minutes: str) -> list:
    # what two otherwise idle cores would take: the CPU seconds split over both
    bound = TARGET * r["cpu_per_sample"] / 2 / 60
    return [r["workers"], r["scenes"], r["samples"], f"{r['wall']:.1f}", f"{r['per_min']:.0f}",
            f"{r['cpu_per_sample']:.3f}", minutes, f"{bound:.1f}"]


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=40)
    ap.add_argument("--per-scene", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--full", action="store_true", help="measure 10,000 samples on 2 workers")
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity") and len(os.sched_getaffinity(0)) > 2:
        os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:2])
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    rows, results = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (1, 2):
            r = run(Path(tmp) / f"w{workers}", workers, args.scenes, args.per_scene, args.seed)
            results.append(r)
            rows.append(_row(r, f"{TARGET / r['per_min']:.1f} (extrapolated)"))
        same = file_hashes(Path(tmp) / "w1") == file_hashes(Path(tmp) / "w2")
        if args.full:
            per_scene = args.per_scene
            r = run(Path(tmp) / "full", 2, -(-TARGET // per_scene), per_scene, args.seed)
            rows.append(_row(r, f"{r['wall'] / 60 * TARGET / max(r['samples'], 1):.1f} "
                                f"(measured)"))
    print_table(f"hsi synth throughput ({cores} cores; load average {load:.1f} at start)",
                ["workers", "scenes", "accepted samples", "wall s", "samples / min",
                 "CPU s / sample", "minutes for 10,000", "CPU-bound minutes, 2 free cores"],
                rows)
    print(f"\naccepted per action (2 workers): {results[-1]['accepted']}")
    print(f"1-worker and 2-worker outputs identical: {same}")


if __name__ == "__main__":
    main()
