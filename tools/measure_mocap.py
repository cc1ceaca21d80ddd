"""Mocap import figures on the real CMU takes: heights, BVH vs ASF/AMC agreement (take 01_01),
and the save_bvh -> load_bvh round trip of every take.

    python tools/measure_mocap.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from benchlib import print_table  # noqa: E402

from msq.io import load_asf_amc, load_bvh, save_bvh  # noqa: E402
from msq.skeleton import bone_lengths, standing_height  # noqa: E402
from msq_hsi.paths import data_root  # noqa: E402

# true capture rates where the BVH header is wrong (../shared/data/cmu/SOURCES.md; 19_14 measured)
TRUE_FPS = {"74_12": 60.0, "19_14": 60.0}


def main() -> None:
    cmu = data_root() / "cmu"
    if not cmu.is_dir():
        sys.exit(f"{cmu} is absent: the real CMU takes are needed")
    rows = []
    for path in sorted(cmu.glob("*.bvh")):
        take = path.stem
        motion = load_bvh(path, fps=TRUE_FPS.get(take))
        m30 = motion.resample(30.0)
        with tempfile.TemporaryDirectory() as tmp:
            back = load_bvh(save_bvh(m30, Path(tmp) / f"{take}.bvh"))
        err = np.linalg.norm(back.joints - m30.joints, axis=-1) * 100
        std = bone_lengths(motion.joints)[:, 1:].std(0) * 1000
        rows.append([take, motion.meta.get("rig"), f"{motion.num_frames} @ {motion.fps:g}",
                     f"{standing_height(motion.joints[:1]):.3f}", f"{std.max():.2f}",
                     f"{err.mean():.3f}", f"{np.percentile(err, 95):.3f}", f"{err.max():.3f}"])
    print_table("CMU takes: import and BVH round trip (save_bvh -> load_bvh at 30 fps)",
                ["take", "rig", "frames @ fps", "height of frame 0 (m)",
                 "max bone-length std (mm)", "round trip mean (cm)", "p95 (cm)", "max (cm)"],
                rows)
    bvh = load_bvh(cmu / "01_01.bvh")
    amc = load_asf_amc(cmu / "01.asf", cmu / "01_01.amc")
    n = min(len(bvh), len(amc))
    err = np.linalg.norm(bvh.joints[:n] - amc.joints[:n], axis=-1) * 100
    print()
    print_table("01_01: BVH vs ASF/AMC after retargeting (all frames x 22 joints)",
                ["frames", "mean (cm)", "p95 (cm)", "max (cm)", "worst frame mean (cm)"],
                [[n, f"{err.mean():.3f}", f"{np.percentile(err, 95):.3f}", f"{err.max():.3f}",
                  f"{err.mean(1).max():.3f}"]])


if __name__ == "__main__":
    main()
