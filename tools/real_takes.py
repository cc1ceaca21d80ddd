"""The real CMU takes as tokenizer data and as a real test: write the training takes (and their
mirror images) as Motion NPZ, and measure a tokenizer's reconstruction on the held-out takes.

    python tools/real_takes.py write --out outputs/corpus/real_train
    python tools/real_takes.py measure --checkpoint checkpoints/msq-h3d263

Takes: the 6 BVH takes of ../shared/data/cmu and the 27 ASF/AMC takes of cmu/asfamc/NN/.
Held out (never written for training): BVH 131_02 and 19_14 (the tokenizers' existing real
test) and one ASF/AMC take per subject, 01_05 (playground), 02_04 (subject 02's activities),
03_03 (uneven terrain). `measure` cuts each held-out take into 120-frame windows at 20 fps
(stride 60) and prints, per take and overall, the root-aligned MPJPE (mm) of the tokenizer's
round trip (`msq.train.evaluate.reconstruct_motion`: joints decoded from the window's own
tokens).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

HELD_BVH = ("131_02", "19_14")
HELD_AMC = ("01_05", "02_04", "03_03")
WINDOW, STRIDE = 120, 60


def takes(root: Path) -> dict[str, object]:
    """{name: Motion} of every take (BVH at the rate msq.train.data knows, ASF/AMC at 120)."""
    from msq.io import load_asf_amc
    from msq.train.data import load_cmu

    names = [p.stem for p in sorted(root.glob("*.bvh"))]
    out = dict(zip(names, load_cmu(root, names), strict=True))
    for sub in sorted((root / "asfamc").iterdir()):
        asf = sub / f"{sub.name}.asf"
        for amc in sorted(sub.glob("*.amc")):
            out[amc.stem] = load_asf_amc(asf, amc)
    return out


def mirrored(joints: np.ndarray) -> np.ndarray:
    """Joints `(T, 22, 3)` z-up mirrored left-right (x -> -x, left and right joints swapped)."""
    from msq.skeleton import JOINT_NAMES

    swap = [JOINT_NAMES.index(n.replace("l_", "r_", 1) if n.startswith("l_") else
                              n.replace("r_", "l_", 1) if n.startswith("r_") else n)
            for n in JOINT_NAMES]
    out = joints[:, swap].copy()
    out[..., 0] *= -1.0
    return out


def write(root: Path, out: Path) -> None:
    from msq.motion import Motion

    out.mkdir(parents=True, exist_ok=True)
    n = 0
    for name, m in takes(root).items():
        if name in HELD_BVH + HELD_AMC:
            continue
        m = m.resample(30.0)
        for tag, joints in (("", m.joints), ("_mirror", mirrored(m.joints))):
            Motion(joints.astype(np.float32), 30.0, text="", meta={"source": f"cmu {name}"
                                                                    f"{tag}"}).save(
                out / f"cmu_{name}{tag}.npz")
            n += 1
    print(f"{out}: {n} motions (training takes and their mirror images), held out: "
          f"{', '.join(HELD_BVH + HELD_AMC)}")


def measure(root: Path, checkpoints: list[str]) -> None:
    import torch

    from msq.motion import Motion
    from msq.tokenizer import MSQTokenizer
    from msq.train.evaluate import reconstruct_motion

    torch.set_num_threads(2)
    toks = {c: MSQTokenizer.from_pretrained(c) for c in checkpoints}  # a bad path fails first
    all_takes = takes(root)
    print("| take | windows | " + " | ".join(checkpoints) + " |")
    print("|---|---|" + "---|" * len(checkpoints))
    pooled: dict[str, list[float]] = {c: [] for c in checkpoints}
    for name in HELD_BVH + HELD_AMC:
        m = all_takes[name].resample(20.0)
        starts = range(0, max(len(m.joints) - WINDOW, 0) + 1, STRIDE)
        row = []
        for c, tok in toks.items():
            with torch.no_grad():
                errs = [reconstruct_motion(tok, Motion(m.joints[s:s + WINDOW], 20.0))[2][
                    "mpjpe_root_mm"] for s in starts]
            pooled[c] += errs
            row.append(f"{np.mean(errs):.1f}")
        print(f"| {name} | {len(starts)} | " + " | ".join(row) + " |")
    print("| all held-out windows | " + str(len(pooled[checkpoints[0]])) + " | "
          + " | ".join(f"{np.mean(v):.1f}" for v in pooled.values()) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=["write", "measure"])
    ap.add_argument("--root", default=None, help="the CMU folder (default ../shared/data/cmu)")
    ap.add_argument("--out", default="outputs/corpus/real_train")
    ap.add_argument("--checkpoint", nargs="+", default=["checkpoints/msq-h3d263"])
    args = ap.parse_args()
    from msq_hsi.paths import data_root

    root = Path(args.root) if args.root else data_root() / "cmu"
    if not root.is_dir() or not (root / "asfamc").is_dir():
        raise SystemExit(f"{root}: not found, or without asfamc/; the real CMU takes are needed "
                         "(../shared/data/cmu)")
    for c in args.checkpoint if args.what == "measure" else ():
        if not (Path(c) / "config.json").is_file():
            raise SystemExit(f"--checkpoint {c}: not a tokenizer folder (no config.json)")
    if args.what == "write":
        write(root, Path(args.out))
    else:
        measure(root, args.checkpoint)


if __name__ == "__main__":
    main()
