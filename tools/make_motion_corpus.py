"""Write a synthetic motion corpus for tokenizer training: one Motion NPZ per seed.

    python tools/make_motion_corpus.py --out outputs/corpus/train --seeds 0:600
    python tools/make_motion_corpus.py --out outputs/corpus/heldout --seeds 100000:100060

Each seed draws a body (`BodyShape.sample`) and a random programme of phases built with
`hsi.synth.sequence.MotionSequence` (no scene, so walks are straight-line plans between random
waypoints): walks, idles, sit down / stand up on a seat and lie down / get up on a bed, both seat
and bed being free-standing `Support` rectangles. Everything depends on the seed only, so a corpus
is reproducible and a held-out split is just a disjoint seed range. All motions are 30 fps, z-up;
`msq.train.data` resamples to 20 fps for h3d263.

This lives in tools/ because `msq` must not import `hsi` (DESIGN.md dependency direction).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hsi.synth.parametric_body import BodyShape  # noqa: E402
from hsi.synth.sequence import MotionSequence  # noqa: E402
from hsi.synth.supports import free_support  # noqa: E402
from hsi.synth.walk import synth_idle  # noqa: E402
from msq.motion import Motion  # noqa: E402


def synth_motion(seed: int, fps: float = 30.0) -> Motion:
    """One seeded compound motion (3 to 5 phases); falls back to walk + idle if a sit/lie plan
    fails for this seed, so every seed yields a motion."""
    rng = np.random.default_rng(seed)
    shape = BodyShape.sample(rng)
    start_yaw = float(rng.uniform(-math.pi, math.pi))
    try:
        seq = MotionSequence(shape, rng, start_yaw=start_yaw, fps=fps)
        actions = []
        for _ in range(int(rng.integers(2, 5))):
            here = seq.last.ankles[0].mean(0)[:2]
            kind = rng.choice(["walk", "walk", "sit", "lie", "hold"], p=[.3, .2, .3, .1, .1])
            if kind == "walk":
                ang = rng.uniform(-math.pi, math.pi)
                seq.walk_to(here + rng.uniform(1.0, 4.0) * np.array([math.cos(ang), math.sin(ang)]))
            elif kind == "hold":
                seq.hold(float(rng.uniform(0.5, 2.0)))
            else:
                sup = free_support(rng, here, str(kind))
                seq.walk_to_support(sup, action=str(kind))
                if kind == "sit":
                    seq.sit_down(sup, hold_s=float(rng.uniform(0.3, 2.0))).stand_up()
                else:
                    seq.lie_down(sup, hold_s=float(rng.uniform(0.3, 1.5))).get_up()
            actions.append(str(kind))
        motion = seq.motion(text=" then ".join(actions))
    except Exception as err:  # noqa: BLE001 (a planner refusal for this seed: fall back)
        motion = synth_idle(float(rng.uniform(2.0, 5.0)), shape, rng, fps=fps, text="stand")
        motion = motion.copy(meta=dict(motion.meta, fallback=repr(err)[:200]))
    return motion.copy(meta=dict(motion.meta, seed=int(seed)))


def parse_seeds(text: str) -> range:
    a, _, b = text.partition(":")
    return range(int(a), int(b)) if b else range(int(a), int(a) + 1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True, help="folder for seed_XXXXXX.npz files")
    ap.add_argument("--seeds", default="0:600", help="seed range A:B (B exclusive)")
    ap.add_argument("--fps", type=float, default=30.0)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    frames = fallbacks = 0
    seeds = parse_seeds(args.seeds)
    for seed in seeds:
        path = out / f"seed_{seed:06d}.npz"
        if path.exists():  # resumable: a rerun only fills the gaps
            continue
        m = synth_motion(seed, args.fps)
        fallbacks += "fallback" in m.meta
        frames += m.num_frames
        m.save(path)
    print(f"{out}: {len(seeds)} seeds, {frames} new frames ({frames / args.fps / 60:.1f} min), "
          f"{fallbacks} fallbacks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
