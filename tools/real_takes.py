"""The real CMU takes as tokenizer data and as a real test: write the training takes (and their
mirror images) as Motion NPZ, and measure a tokenizer's reconstruction on the held-out takes.

    python tools/real_takes.py write --out outputs/corpus/real_train
    python tools/real_takes.py write --out outputs/corpus/real_aug --speeds 1 0.8 1.25 --bodies 2
    python tools/real_takes.py measure --checkpoint checkpoints/msq-h3d263
    python tools/real_takes.py control --checkpoint checkpoints/msq-t2m

Augmentation (`write`): every training take and its mirror image, at each `--speeds` factor
(played that much faster: 0.8 is slower; the poses are the take's, their timing is not), each
also retargeted onto `--bodies` seeded synthetic body shapes (`hsi.synth.parametric_body.
BodyShape.sample`: every bone keeps its direction and gets the shape's length, the path scales
with the leg length, the lowest foot keeps its height). h3d263 puts every motion on one
canonical body, so body shapes reach only joints66 tokenizers; speeds reach both.

Takes: the 6 BVH takes of ../shared/data/cmu and the 27 ASF/AMC takes of cmu/asfamc/NN/.
Held out (never written for training): BVH 131_02 and 19_14 (the tokenizers' existing real
test) and one ASF/AMC take per subject, 01_05 (playground), 02_04 (subject 02's activities),
03_03 (uneven terrain). `measure` cuts each held-out take into 120-frame windows at 20 fps
(stride 60) and prints, per take and overall, the root-aligned MPJPE (mm) of the tokenizer's
round trip (`msq.train.evaluate.reconstruct_motion`: joints decoded from the window's own
tokens). `control` (a generator bundle) runs trajectory control along each held-out window's
own pelvis path (no text, cfg 4, seed = the window's index) with the encoder's and with the
fitted pelvis tokens (`msq.tasks.token_fit`), and prints the MSQ(1, 1) path error of those
tokens and the tokens-alone pelvis error of the output (root=tokens), in cm, the fitted one also
split into its ground-plane and height parts.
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


SPEEDS = (0.25, 4.0)  # the speed factors `write` takes (1 = the take as captured)


def check_augment(speeds: tuple[float, ...], bodies: int) -> tuple[float, ...]:
    """The distinct speed factors of `speeds`, in order; ValueError for a factor outside SPEEDS,
    two factors that would share a file name, no factor at all, or a negative body count."""
    out = tuple(dict.fromkeys(float(f) for f in speeds))
    bad = [f for f in out if not SPEEDS[0] <= f <= SPEEDS[1]]  # NaN fails here too
    if not out or bad:
        raise ValueError(f"speed factor(s) {bad or list(speeds)}: expected one or more in "
                         f"{SPEEDS[0]:g}-{SPEEDS[1]:g} (1 = the take as captured)")
    tags = [f"{f:g}" for f in out]
    if len(set(tags)) != len(tags):
        raise ValueError(f"speed factors {list(out)} name the same files ({tags}); give "
                         "factors that differ in their first 6 digits")
    if isinstance(bodies, bool) or int(bodies) != bodies or bodies < 0:
        raise ValueError(f"bodies={bodies!r}: expected a body-shape count >= 0")
    return out


def faster(joints: np.ndarray, fps: float, factor: float) -> np.ndarray:
    """Joints `(T, 22, 3)` at `fps` played `factor` times as fast, at `fps` again
    (`Motion.resample` between the two rates): about `T / factor` frames, float32 (the input
    array itself at factor 1)."""
    from msq.motion import Motion

    (factor,) = check_augment((factor,), 0)
    if factor == 1.0:
        return joints
    return Motion(joints, fps * factor).resample(fps).joints


def retargeted(joints: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Joints `(T, 22, 3)` z-up on the body with bone `lengths` `(22,)`: every bone keeps its
    direction, the path scales by the ratio of leg lengths (h3d263's `uniform_skeleton`), and the
    body is moved vertically so its lowest foot joint over the take is where the source's was."""
    from msq.representation.h3d263 import uniform_skeleton
    from msq.skeleton import FEET, NUM_JOINTS

    lengths = np.asarray(lengths, dtype=np.float64)
    joints = np.asarray(joints)
    if joints.ndim != 3 or joints.shape[1:] != (NUM_JOINTS, 3) or len(joints) < 1:
        raise ValueError(f"joints of shape {joints.shape}: expected (T, {NUM_JOINTS}, 3)")
    if lengths.shape != (NUM_JOINTS,) or not np.isfinite(lengths).all() or (lengths[1:] <= 0
                                                                              ).any():
        raise ValueError(f"bone lengths of shape {lengths.shape}: expected ({NUM_JOINTS},) "
                         "finite metres, > 0 for every bone (entry 0 unused)")
    # (a zero-length source bone takes h3d263's y-up rest direction: CMU bones are never 0)
    out = uniform_skeleton(joints.astype(np.float64), lengths)
    out[..., 2] += joints[:, FEET, 2].min() - out[:, FEET, 2].min()
    return out


def write(root: Path, out: Path, speeds: tuple[float, ...] = (1.0,), bodies: int = 0,
          seed: int = 0) -> int:
    """The training takes (and mirrors, speeds, bodies) as Motion NPZ at 30 fps in `out`; the
    number written."""
    from hsi.synth.parametric_body import BodyShape
    from msq.motion import Motion

    speeds = check_augment(speeds, bodies)  # before writing anything
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    shapes = [BodyShape.sample(rng) for _ in range(bodies)]
    n = 0
    for name, m in takes(root).items():
        if name in HELD_BVH + HELD_AMC:
            continue
        m = m.resample(30.0)
        for tag, joints in (("", m.joints), ("_mirror", mirrored(m.joints))):
            for f in speeds:
                moved = faster(joints, 30.0, f)
                stag = "" if f == 1.0 else f"_x{f:g}"
                variants = [("", moved)] + [(f"_body{b}", retargeted(moved, shape.lengths))
                                            for b, shape in enumerate(shapes)]
                for btag, j in variants:
                    label = f"{tag}{stag}{btag}"
                    Motion(j.astype(np.float32), 30.0, text="",
                           meta={"source": f"cmu {name}{label}"}).save(
                        out / f"cmu_{name}{label}.npz")
                    n += 1
    print(f"{out}: {n} motions (training takes and their mirror images, speeds "
          f"{list(speeds)}, {bodies} body shape(s)), held out: {', '.join(HELD_BVH + HELD_AMC)}")
    return n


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


def control_paths(root: Path, checkpoint: str, fit_iters: int = 40,
                  foot_fit_iters: int = 60) -> None:
    import time

    import torch

    from msq.tasks.control import control
    from msq.transformer_io import load_generator

    torch.set_num_threads(2)
    gen = load_generator(checkpoint)
    all_takes, start = takes(root), time.perf_counter()
    print(f"command: python tools/real_takes.py control --checkpoint {checkpoint} "
          f"--fit-iters {fit_iters} --foot-fit-iters {foot_fit_iters}")
    print("| take | windows | path tokens, encoded | fitted | tokens alone, encoded | fitted | "
          "fitted: horizontal | fitted: height | all scales' root, no foot fit | foot fit |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    pooled: list[list[float]] = []
    for name in HELD_BVH + HELD_AMC:
        m = all_takes[name].resample(20.0)
        rows = []
        for k, s in enumerate(range(0, max(len(m.joints) - WINDOW, 0) + 1, STRIDE)):
            path = m.joints[s:s + WINDOW, 0].astype(np.float64)
            row = []
            # the encoder's tokens alone, then the fitted ones without and with the foot fit
            for how, feet in (("encode", 0), ("fit", 0), ("fit", foot_fit_iters)):
                out, err = control(gen, path, None, cfg_scale=4.0, seed=k, root="tokens",
                                   pelvis_tokens=how, fit_iters=fit_iters,
                                   foot_fit_iters=feet)
                fit = out.meta.get("pelvis_fit_cm", [np.nan, np.nan])
                off = (out.joints[:, 0] - path) * 100.0
                row.append((fit[0], fit[1], err, np.linalg.norm(off[:, :2], axis=1).mean(),
                            np.abs(off[:, 2]).mean(), out.meta["generated_pelvis_error_cm"]))
            rows.append([row[1][0], row[1][1], row[0][2], row[1][2], row[1][3], row[1][4],
                         row[1][5], row[2][5]])
        pooled += rows
        print(f"| {name} | {len(rows)} | " + " | ".join(f"{v:.1f}" for v in np.mean(rows, 0))
              + " |")
    print(f"| all | {len(pooled)} | " + " | ".join(f"{v:.1f}" for v in np.mean(pooled, 0))
          + f" |\n({time.perf_counter() - start:.0f} s; 2 threads)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("what", choices=["write", "measure", "control"])
    ap.add_argument("--root", default=None, help="the CMU folder (default ../shared/data/cmu)")
    ap.add_argument("--out", default="outputs/corpus/real_train")
    ap.add_argument("--checkpoint", nargs="+", default=None,
                    help="measure: tokenizer folders (default checkpoints/msq-h3d263); "
                    "control: one generator bundle (default checkpoints/msq-t2m)")
    ap.add_argument("--speeds", nargs="+", type=float, default=[1.0],
                    help="write: speed factors of every take (1 = as captured)")
    ap.add_argument("--bodies", type=int, default=0,
                    help="write: also retarget every variant onto this many body shapes")
    ap.add_argument("--seed", type=int, default=0, help="write: seed of the body shapes")
    ap.add_argument("--fit-iters", type=int, default=40,
                    help="control: fitting steps of the pelvis tokens")
    ap.add_argument("--foot-fit-iters", type=int, default=60,
                    help="control: foot-fit steps of the last column (msq.tasks.foot_fit)")
    args = ap.parse_args()
    from msq_hsi.paths import data_root

    root = Path(args.root) if args.root else data_root() / "cmu"
    if not root.is_dir() or not (root / "asfamc").is_dir():
        raise SystemExit(f"{root}: not found, or without asfamc/; the real CMU takes are needed "
                         "(../shared/data/cmu)")
    default = "checkpoints/msq-t2m" if args.what == "control" else "checkpoints/msq-h3d263"
    checkpoints = args.checkpoint or [default]
    if args.what == "control" and len(checkpoints) != 1:
        ap.error("control: give one --checkpoint (a generator bundle)")
    for c in checkpoints if args.what != "write" else ():
        if not (Path(c) / "config.json").is_file():
            raise SystemExit(f"--checkpoint {c}: not a model folder (no config.json)")
    if args.what == "write":
        try:
            speeds = check_augment(tuple(args.speeds), args.bodies)
        except ValueError as err:
            ap.error(f"--speeds / --bodies: {err}")
        write(root, Path(args.out), speeds, args.bodies, args.seed)
    elif args.what == "control":
        if args.fit_iters < 0:
            ap.error(f"--fit-iters {args.fit_iters}: expected a number of steps >= 0")
        if args.foot_fit_iters < 0:
            ap.error(f"--foot-fit-iters {args.foot_fit_iters}: expected a number of steps >= 0")
        control_paths(root, checkpoints[0], args.fit_iters, args.foot_fit_iters)
    else:
        measure(root, checkpoints)


if __name__ == "__main__":
    main()
