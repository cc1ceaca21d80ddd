"""Throughput of the motion representations: frames per second of encode and decode.

    python tools/bench_representation.py [--repeats 5]

Uses every real take in ../shared/data/cmu (resampled to 20 fps, concatenated in time), or a
generated motion of the same size when that folder is absent.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import best_of, print_table  # noqa: E402

from msq.representation import get_representation  # noqa: E402
from msq_hsi.paths import data_root  # noqa: E402


def _motions() -> tuple[str, list[np.ndarray]]:
    cmu = data_root() / "cmu"
    if cmu.is_dir():
        from msq.io import load_bvh

        takes = [load_bvh(p).resample(20.0).joints for p in sorted(cmu.glob("*.bvh"))]
        return f"{len(takes)} real CMU takes at 20 fps", takes
    rng = np.random.default_rng(0)
    walk = np.cumsum(rng.normal(scale=0.01, size=(2000, 22, 3)), axis=0) + [0, 0, 1.0]
    return "a generated 2000-frame random walk (../shared/data absent)", [walk]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    source, motions = _motions()
    frames = sum(len(m) for m in motions)
    rows = []
    for name in ("h3d263", "joints66"):
        rep = get_representation(name)
        feats = [rep.encode(m) for m in motions]
        t_enc = best_of(lambda rep=rep: [rep.encode(m) for m in motions], args.repeats)
        t_dec = best_of(lambda rep=rep, feats=feats: [rep.decode(f) for f in feats], args.repeats)
        err = max(
            float(np.linalg.norm(rep.decode(f) - rep.canonicalize(m), axis=-1).mean())
            for f, m in zip(feats, motions, strict=True)
        )
        rows.append([name, frames, f"{frames / t_enc:,.0f}", f"{frames / t_dec:,.0f}",
                     f"{err * 1000:.2e}"])
    print_table(
        f"Representation throughput on {source}",
        ["representation", "frames", "encode frames/s", "decode frames/s",
         "worst take mean round-trip error (mm)"],
        rows,
    )


if __name__ == "__main__":
    main()
