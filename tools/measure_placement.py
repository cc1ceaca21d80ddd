"""Placement error of a tokenizer on motions in scenes: how far from the true pelvis the
tokenizer's own reconstruction puts the body (stage 2's floor on goal distance).

    python tools/measure_placement.py [--dataset outputs/synth200] [--split test]
        [--tokenizer checkpoints/msq-t2m/tokenizer checkpoints/msq-joints66] [--limit 0]

Each motion (scene frame, resampled to the tokenizer's rate) is encoded and decoded by the
tokenizer and put back in the scene: h3d263 (canonical: start at the origin facing +y, canonical
body) through the motion's start frame (`hsi.stage2.frames.motion_frame`, exact to 1e-7 m),
joints66 (absolute positions) in the start frame's translation. Prints, per action and
overall, the mean over frames of the horizontal pelvis error, the last frame's (where goal
distance is measured) and its 90th percentile, and the root-aligned MPJPE.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np  # noqa: E402
import torch  # noqa: E402
from benchlib import print_table  # noqa: E402


def errors(tok, joints: np.ndarray) -> tuple[np.ndarray, float]:
    """(per-frame horizontal pelvis error (T,), root-aligned MPJPE) of one motion `(T, 22, 3)`
    at the tokenizer's rate, in the scene frame."""
    from hsi.stage2.frames import motion_frame
    from scenes.crop import apply_transform

    rep = tok.representation
    j = np.asarray(joints, np.float64)
    if rep.name == "h3d263":
        frame = motion_frame(j, rep.canonicalize(j))
    else:  # absolute positions: only the start position is taken out
        frame = np.eye(4)
        frame[:2, 3] = -j[0, 0, :2]
    start = apply_transform(frame, j)
    with torch.no_grad():
        out = tok.decode(tok.encode(torch.from_numpy(rep.encode(start))[None]))
    dec = rep.decode(out[0].numpy())
    back = apply_transform(np.linalg.inv(frame), dec)
    t = min(len(back), len(j))
    pelvis = np.linalg.norm(back[:t, 0, :2] - j[:t, 0, :2], axis=-1)
    aligned = (back[:t] - back[:t, :1]) - (j[:t] - j[:t, :1])
    return pelvis, float(np.linalg.norm(aligned, axis=-1).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset", default="outputs/synth200")
    ap.add_argument("--split", default="test")
    ap.add_argument("--tokenizer", nargs="+",
                    default=["checkpoints/msq-t2m/tokenizer", "checkpoints/msq-joints66"])
    ap.add_argument("--limit", type=int, default=0, help="first N motions (0 = all)")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    from hsi.synth.humanise import open_dataset
    from msq.motion import Motion
    from msq.tokenizer import MSQTokenizer

    data = open_dataset(args.dataset, split=args.split)
    n = len(data) if args.limit <= 0 else min(args.limit, len(data))
    rows = []
    for path in args.tokenizer:
        tok = MSQTokenizer.from_pretrained(path)
        per: dict[str, list[tuple[float, float, float]]] = {}
        for i in range(n):
            s = data[i]
            j = Motion(s.motion.joints, s.motion.fps).resample(tok.fps).joints
            pelvis, mpjpe = errors(tok, j)
            per.setdefault(s.action, []).append((pelvis.mean(), pelvis[-1], mpjpe))
        per["all"] = [v for k in list(per) for v in per[k]]
        for action, vals in per.items():
            v = np.array(vals)
            rows.append([Path(path).name if Path(path).name != "tokenizer" else
                         Path(path).parent.name + "/tokenizer", tok.config.representation,
                         action, len(v), f"{v[:, 0].mean() * 100:.1f}",
                         f"{v[:, 1].mean() * 100:.1f}", f"{np.percentile(v[:, 1], 90) * 100:.1f}",
                         f"{v[:, 2].mean() * 1000:.1f}"])
    header = ["tokenizer", "repr", "action", "motions", "pelvis cm (mean)", "last frame cm",
              "last p90 cm", "MPJPE root-aligned mm"]
    print_table("Tokenizer placement error on motions in scenes", header, rows)


if __name__ == "__main__":
    main()
