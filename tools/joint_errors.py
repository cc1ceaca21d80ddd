"""Where a tokenizer loses motion: root-aligned error per joint group over captioned windows.

    python tools/joint_errors.py --checkpoint checkpoints/msq-h3d263 \
        checkpoints/msq-h3d263-everyday --folder outputs/captions/heldout_day \
        --words waves claps raises punch "reaches up" points

Each window of `--folder` (Motion NPZ, e.g. `tools/make_caption_corpus.py` output) whose first
caption line holds one of `--words` (all windows without `--words`; the first `--limit`, in
name order) goes through the tokenizer and back (`msq.train.evaluate.reconstruct_motion`, at the
tokenizer's rate). The table gives, per checkpoint, the mean over windows of the root-aligned
joint error of the wrists, the elbows and every other joint, and the window's root-aligned
MPJPE. An average MPJPE can hide a body part given back at rest: the shipped h3d263 tokenizers
keep the other joints near 5 mm while the wrists of arm gestures are 300 mm off (README,
"Shipped tokenizers").
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import print_table  # noqa: E402

from msq.skeleton import JOINT_INDEX  # noqa: E402

GROUPS = {"wrists": ("l_wrist", "r_wrist"), "elbows": ("l_elbow", "r_elbow")}


def pick(folder: Path, words: list[str], limit: int) -> list[Path]:
    """The first `limit` windows of `folder` whose canonical caption holds one of `words`."""
    from msq.motion import Motion

    paths = sorted(folder.glob("*.npz"))
    if not paths:
        raise SystemExit(f"{folder}: no .npz motion windows (make them with "
                         "tools/make_caption_corpus.py --out FOLDER)")
    out = []
    for p in paths:
        caption = Motion.load(p).text.split("\n")[0]
        if not words or any(w in caption for w in words):
            out.append(p)
        if len(out) == limit:
            break
    if not out:
        raise SystemExit(f"{folder}: no window's caption holds any of {words}")
    return out


def group_errors(rec: np.ndarray, ref: np.ndarray) -> dict[str, float]:
    """Root-aligned error (mm) `{group: mean}` of joints `(T, 22, 3)`: the GROUPS and "other"."""
    e = np.linalg.norm((rec - rec[:, :1]) - (ref - ref[:, :1]), axis=-1).mean(0) * 1000.0
    out, used = {}, set()
    for name, joints in GROUPS.items():
        idx = [JOINT_INDEX[j] for j in joints]
        out[name] = float(e[idx].mean())
        used |= set(idx)
    out["other"] = float(np.delete(e, sorted(used)).mean())
    return out


def measure(checkpoint: str, windows: list[Path]) -> dict[str, float]:
    from msq.motion import Motion
    from msq.tokenizer import MSQTokenizer
    from msq.train.evaluate import reconstruct_motion

    tok = MSQTokenizer.from_pretrained(checkpoint)
    rows = []
    for p in windows:
        rec, ref, figs = reconstruct_motion(tok, Motion.load(p))
        rows.append({**group_errors(rec.joints, ref.joints), "mpjpe": figs["mpjpe_root_mm"]})
    return {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", nargs="+", required=True, help="tokenizer folders")
    ap.add_argument("--folder", required=True, help="folder of Motion NPZ windows")
    ap.add_argument("--words", nargs="*", default=[], help="caption words that pick windows")
    ap.add_argument("--limit", type=int, default=40, help="windows at most")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    import torch

    torch.set_num_threads(args.threads)
    windows = pick(Path(args.folder), args.words, args.limit)
    rows = []
    for ck in args.checkpoint:
        m = measure(ck, windows)
        rows.append([ck, len(windows), f"{m['wrists']:.1f}", f"{m['elbows']:.1f}",
                     f"{m['other']:.1f}", f"{m['mpjpe']:.1f}"])
    print_table(f"root-aligned joint error (mm) over windows of {args.folder}",
                ["checkpoint", "windows", "wrists", "elbows", "other joints", "MPJPE"], rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
