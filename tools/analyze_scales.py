"""The paper's Table 1 on our data: MPJPE of a tokenizer decoding only scales 1..s ("MSQ(1,s)")
and all scales but s ("without MSQ(s)"), on the held-out synthetic windows; and its Fig. 4, the
same variants drawn for one held-out motion.

    python tools/analyze_scales.py --checkpoint checkpoints/msq-h3d263 [--heldout DIR] \
        [--out-md docs/table1.md] [--figure docs/fig4.png [--motion K] [--figure-frames 4]]

Prints a markdown table (scales are 1-based here, as in the paper) and writes it to --out-md.
The paper's trends are the check: MPJPE falls as s grows, and dropping scale 1 hurts most.
--figure draws a grid of skeleton frames: one row per variant (ground truth, MSQ(1,1) ...
MSQ(1,S), without MSQ(1)), one column per time, every column seen by the same camera (centred on
the ground truth's pelvis). Table A4 (2/4/6/8-scale models trained with the same budget) is
tools/scale_presets_a4.py.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tools"))

from benchlib import command, machine  # noqa: E402

from msq.metrics import mpjpe  # noqa: E402
from msq.skeleton import KINEMATIC_CHAINS  # noqa: E402
from msq.tokenizer import MSQTokenizer  # noqa: E402
from msq.train import data as D  # noqa: E402
from msq.train.evaluate import windows_tensor  # noqa: E402
from msq.train.metrics import evaluate_reconstruction  # noqa: E402
from msq_hsi.atomic import atomic_path, write_atomic  # noqa: E402

CHAIN_COLOURS = ("#d62728", "#1f77b4", "#333333", "#ff7f0e", "#2ca02c")
HEADER = ["variant", "scales decoded", "MPJPE mm", "root-aligned mm", "local mm"]


def table_variants(num_scales: int) -> list[tuple[str, list[int]]]:
    """Table 1's rows: `(name, 0-based scales decoded)`, MSQ(1,s) for every s, then
    "without MSQ(s)" for every s."""
    S = num_scales
    return ([(f"MSQ(1,{s})", list(range(s))) for s in range(1, S + 1)]
            + [(f"without MSQ({s})", [k for k in range(S) if k != s - 1])
               for s in range(1, S + 1)])


def figure_variants(num_scales: int) -> list[tuple[str, list[int]]]:
    """Fig. 4's reconstructed rows: MSQ(1,1) ... MSQ(1,S), then without MSQ(1)."""
    return table_variants(num_scales)[:num_scales + 1]


def scale_table(model: MSQTokenizer, x, n) -> list[dict]:
    """One dict per Table 1 row: name, scales (0-based), mpjpe_mm, mpjpe_root_mm,
    mpjpe_local_mm."""
    rows = []
    for name, scales in table_variants(model.num_scales):
        r = evaluate_reconstruction(model, x, n, scales=scales)
        rows.append({"name": name, "scales": scales, "mpjpe_mm": r["mpjpe_mm"],
                     "mpjpe_root_mm": r["mpjpe_root_mm"],
                     "mpjpe_local_mm": r["mpjpe_local_mm"]})
    return rows


def markdown_table(rows: Sequence[dict], title: str) -> str:
    lines = [f"## {title}", "", f"machine: {machine()}", f"command: {command()}", "",
             "| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
    for r in rows:
        decoded = ",".join(str(s + 1) for s in r["scales"]) or "none"
        lines.append(f"| {r['name']} | {decoded} | {r['mpjpe_mm']:.1f} | "
                     f"{r['mpjpe_root_mm']:.1f} | {r['mpjpe_local_mm']:.1f} |")
    return "\n".join(lines) + "\n"


def variant_joints(model: MSQTokenizer, feats: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Ground truth and Fig. 4's variants of one motion's raw features `(T, D)`: a list of
    `(name, joints (T, 22, 3))`, the ground truth being what the representation decodes from
    `feats` (the reference every MPJPE here uses)."""
    import torch

    rep = model.representation
    x = torch.as_tensor(feats, dtype=torch.float32)
    with torch.no_grad():
        ids = model.encode(x)
        out = [("ground truth", rep.decode(x.numpy()))]
        for name, scales in figure_variants(model.num_scales):
            out.append((name, rep.decode(model.decode(ids, scales=scales,
                                                      lengths=[len(x)]).numpy())))
    return out


def plot_variant_grid(variants: Sequence[tuple[str, np.ndarray]], path: str | Path, *,
                      num_frames: int = 4, fps: float | None = None, title: str = "",
                      half_extent: float = 1.0) -> np.ndarray:
    """Save a PNG grid: one row per `(name, joints (T, 22, 3))`, `num_frames` evenly spaced
    frames per row; each column's camera is centred on the first variant's pelvis. Returns the
    frame indices drawn. Row labels carry each variant's MPJPE against the first one."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not variants:
        raise ValueError("plot_variant_grid: no variants to draw")
    ref = np.asarray(variants[0][1])
    if any(np.shape(j) != ref.shape for _, j in variants):
        raise ValueError(f"plot_variant_grid: variants differ in shape "
                         f"{[np.shape(j) for _, j in variants]}; expected all {ref.shape}")
    frames = np.linspace(0, len(ref) - 1, num_frames).round().astype(int)
    top = max(2.0, max(float(np.asarray(j)[frames][..., 2].max()) for _, j in variants))
    rows = len(variants)
    fig = plt.figure(figsize=(2.4 * num_frames + 1.6, 2.4 * rows))
    for r, (name, joints) in enumerate(variants):
        joints = np.asarray(joints)
        err = "" if r == 0 else f"\n{mpjpe(joints, ref):.0f} mm"
        # the grid spans heights 0 .. 1 - 0.3 / rows (subplots_adjust below)
        fig.text(0.01, (1.0 - 0.3 / rows) * (1.0 - (r + 0.5) / rows), name + err, va="center",
                 fontsize=10)
        for c, f in enumerate(frames):
            ax = fig.add_subplot(rows, num_frames, r * num_frames + c + 1, projection="3d")
            for chain, colour in zip(KINEMATIC_CHAINS, CHAIN_COLOURS, strict=True):
                pts = joints[f, list(chain)]
                ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-", color=colour, lw=1.8)
            centre = ref[f, 0]
            ax.set_xlim(centre[0] - half_extent, centre[0] + half_extent)
            ax.set_ylim(centre[1] - half_extent, centre[1] + half_extent)
            ax.set_zlim(0.0, top)
            ax.set_box_aspect((1, 1, 1))
            ax.view_init(elev=12, azim=-60)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_zticks([])
            if r == 0:
                ax.set_title(f"t = {f / fps:.2f} s" if fps else f"frame {f}", fontsize=9)
    fig.subplots_adjust(left=1.6 / (2.4 * num_frames + 1.6), right=1.0, bottom=0.0,
                        top=1.0 - 0.3 / rows, wspace=0.0, hspace=0.05)
    if title:
        fig.suptitle(title, fontsize=10)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=80)
    plt.close(fig)
    return frames


def main(argv: list[str] | None = None) -> int:
    import torch

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--heldout", default=str(REPO / "outputs/corpus/heldout"))
    ap.add_argument("--window", type=int, default=196)
    ap.add_argument("--limit", type=int, default=None, help="first N held-out files")
    ap.add_argument("--out-md", default=None, help="write the markdown table here")
    ap.add_argument("--figure", default=None, help="Fig. 4 grid PNG")
    ap.add_argument("--motion", type=int, default=0, help="held-out motion drawn (index)")
    ap.add_argument("--figure-frames", type=int, default=4, help="frames per row")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    if args.figure and Path(args.figure).suffix.lower() != ".png":
        ap.error(f"--figure {args.figure}: expected a .png file name")
    model = MSQTokenizer.from_pretrained(args.checkpoint)
    clips = D.load_clips(args.heldout, model.config.representation, model.fps, model.dim,
                         args.limit)
    if not clips:
        ap.error(f"--heldout {args.heldout}: no motions found")
    x, n = windows_tensor(clips, args.window)
    rows = scale_table(model, x, n)
    text = markdown_table(rows, f"Scale analysis of {args.checkpoint} ({len(x)} held-out "
                                f"windows of <= {args.window} frames)")
    print(text)
    if args.out_md:
        write_atomic(args.out_md, text)
    if args.figure:
        if not 0 <= args.motion < len(clips):
            ap.error(f"--motion {args.motion}: the held-out set has {len(clips)} motions")
        clip = clips[args.motion]
        feats = np.asarray(clip.features)[:args.window]
        variants = variant_joints(model, feats)
        plot_variant_grid(variants, args.figure, num_frames=args.figure_frames, fps=model.fps,
                          title=f"{Path(args.checkpoint).name}: held-out motion {args.motion} "
                                f"({clip.name}, {len(feats)} frames)")
        print(f"figure ({len(variants)} rows x {args.figure_frames} frames) -> {args.figure}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
