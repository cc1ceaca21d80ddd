"""Speed of the stage-1 model: maps per second at batch 1 and 16, and peak memory.

    python tools/bench_affordance.py [--checkpoint checkpoints/affordance] [--crops DIR]
                                     [--threads 2] [--repeats 5]

Each map is a whole request as `AffordancePredictor.predict_batch` serves it: the input checks,
the crop's geometry (farthest points, neighbours, interpolation weights: k-d trees), the
sentence (from the text encoder's cache after the first call) and the network (one forward for
the regression objective, `sample_steps` for diffusion). The crops are real cached held-out
crops (`python -m hsi.synth.crops`), or the demo bedroom cropped around its bed when none are
given. Prints the best of `--repeats` timings, the share of the geometry, and the process's peak
resident memory.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
from benchlib import print_table  # noqa: E402

from affordance.geometry import Geometry  # noqa: E402
from affordance.predictor import AffordancePredictor  # noqa: E402
from msq_hsi.paths import CHECKOUT  # noqa: E402


def _crops(folder: str | None, n: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, str]]:
    if folder:
        from affordance.data import CropSet

        data = CropSet(folder, n)
        return [(c.xyz, c.rgb, c.label, c.texts[0]) for c in (data.crop(i)
                                                               for i in range(len(data)))]
    from scenes.crop import crop_scene
    from scenes.demo import demo_scene

    room = demo_scene("demo:bedroom")
    out = []
    for k in range(n):
        pts, _ = crop_scene(room, centre_xy=room.instance(2).obb.centre[:2], seed=k)
        out.append((pts.xyz, pts.rgb, pts.label, "lie down on the bed"))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--checkpoint", default=str(CHECKOUT / "checkpoints" / "affordance"))
    ap.add_argument("--crops", default=None)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    model = AffordancePredictor.from_pretrained(args.checkpoint)
    crops = _crops(args.crops, 16)
    rows = []
    for batch in (1, 16):
        items = crops[:batch]
        run = lambda items=items: model.predict_batch(  # noqa: E731
            [c[0] for c in items], [c[1] for c in items], [c[3] for c in items],
            [c[2] for c in items])
        run()  # warm-up: text encoder and caches
        best, geo = float("inf"), float("inf")
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            run()
            best = min(best, time.perf_counter() - t0)
            t1 = time.perf_counter()
            for c in items:
                Geometry.of(c[0])
            geo = min(geo, time.perf_counter() - t1)
        rows.append([batch, f"{best:.3f}", f"{batch / best:.1f}", f"{geo / best:.0%}"])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print_table(f"stage 1 maps ({model.net.cfg.objective}, {model.net.num_parameters()} "
                f"parameters, 8192-point crops)",
                ["batch", "seconds per batch", "maps / s", "geometry share"], rows)
    print(f"\npeak resident memory of the process: {peak:.0f} MB")


if __name__ == "__main__":
    main()
