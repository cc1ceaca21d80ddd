"""Token fitting speed (msq.tasks.token_fit, msq.tasks.foot_fit): wall time of each fit the
tasks run after sampling, on held-out windows with the shipped bundle: control's pelvis-token
fit, the foot fit of a sampled text-to-motion and of a control sample, and inpainting's
kept-part fit with and without the foot terms. Median, min and max over the windows, after one
warm-up call; the first window's fit is not counted.

    python tools/bench_token_fit.py [--checkpoint DIR] [--windows 8] [--frames 160] [--threads 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import command, machine, print_table  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def timed(fn: Callable[..., object], *args: object, **kwargs: object) -> float:
    t0 = time.perf_counter()
    fn(*args, **kwargs)
    return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", default=str(ROOT / "checkpoints" / "msq-t2m"))
    ap.add_argument("--heldout", default=str(ROOT / "outputs" / "captions" / "heldout"))
    ap.add_argument("--windows", type=int, default=8)
    ap.add_argument("--frames", type=int, default=160)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)

    from msq.eval.heldout import load_heldout
    from msq.motion import Motion
    from msq.rotation import rotate_z
    from msq.task_configs import CONTROL_FIT_ITERS, FOOT_FIT_ITERS, INPAINT_FIT_ITERS
    from msq.tasks import generate_ids
    from msq.tasks.control import canonical_transform, trajectory_features
    from msq.tasks.foot_fit import fit_feet_ids
    from msq.tasks.inpaint import inpaint
    from msq.tasks.token_fit import fit_pelvis_ids, root_path
    from msq.transformer_io import load_generator

    gen = load_generator(args.checkpoint)
    tok = gen.tokenizer
    held = load_heldout(args.heldout, None, 196, tok.fps)
    # windows at least this long, cut to it
    picks = [i for i, j in enumerate(held.joints) if len(j) >= args.frames][: args.windows + 1]
    if len(picks) < 2:
        raise SystemExit(f"{args.heldout}: fewer than 2 windows of {args.frames} frames")
    mean = tok.feature_mean.cpu().numpy()
    rows: dict[str, list[float]] = {}
    for n, i in enumerate(picks):
        traj = held.joints[i][: args.frames, 0]
        origin, yaw = canonical_transform(traj)
        feats = trajectory_features(rotate_z(traj - origin, yaw), mean, len(traj))
        goal = root_path(torch.from_numpy(feats))
        ids, frames = generate_ids(gen, [held.texts[i]], [args.frames], cfg_scale=4.0, seed=n)
        src = Motion(held.joints[i][: args.frames], tok.fps, text=held.texts[i])
        times = {
            f"control pelvis tokens ({CONTROL_FIT_ITERS} steps)":
                timed(fit_pelvis_ids, tok, feats, goal),
            f"foot fit, text-to-motion ({FOOT_FIT_ITERS} steps, scales 1-6)":
                timed(fit_feet_ids, tok, ids, frames[0]),
            f"foot fit, control ({FOOT_FIT_ITERS} steps, scales 2-6, asked path)":
                timed(fit_feet_ids, tok, ids, frames[0], goal=goal, fixed_scales=(0,)),
            f"inpaint suffix: sampling + kept-part fit ({INPAINT_FIT_ITERS} steps)":
                timed(inpaint, gen, src, "suffix", fit_feet=False, cfg_scale=4.0),
            f"inpaint suffix: sampling + kept-part fit with foot terms ({INPAINT_FIT_ITERS})":
                timed(inpaint, gen, src, "suffix", fit_feet=True, cfg_scale=4.0),
            "inpaint suffix: sampling alone (no fit)":
                timed(inpaint, gen, src, "suffix", fit_iters=0, cfg_scale=4.0),
        }
        if n == 0:
            continue  # warm-up
        for k, v in times.items():
            rows.setdefault(k, []).append(v)
    print_table(f"token fitting, {args.frames} frames, {len(picks) - 1} held-out windows, "
                f"{machine()}; {command()}",
                ["fit", "median (s)", "min (s)", "max (s)"],
                [[k, f"{statistics.median(v):.3f}", f"{min(v):.3f}", f"{max(v):.3f}"]
                 for k, v in rows.items()])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
