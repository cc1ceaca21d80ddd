"""Matplotlib figures of skeletons: a strip of key frames in 3-D, for quick looks and READMEs.
(Videos of motion in scenes are `hsi.render.renderer`'s job.)"""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np

from msq.skeleton import KINEMATIC_CHAINS
from msq_hsi.atomic import atomic_path

CHAIN_COLOURS = ("#d62728", "#1f77b4", "#333333", "#ff7f0e", "#2ca02c")


def plot_keyframes(
    motions: Sequence[np.ndarray],
    path: str | os.PathLike,
    *,
    labels: Sequence[str] = (),
    num_frames: int = 6,
    fps: float | None = None,
    title: str = "",
) -> None:
    """Save a PNG with `num_frames` evenly spaced frames of each joints array `(T, 22, 3)`
    (z-up); several motions are overlaid in each panel (solid, then dashed), sharing axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    length = min(len(m) for m in motions)
    frames = np.linspace(0, length - 1, num_frames).round().astype(int)
    all_pts = np.concatenate([np.asarray(m)[frames].reshape(-1, 3) for m in motions])
    fig = plt.figure(figsize=(3.0 * num_frames, 3.6))
    styles = ("-", "--", ":")
    for k, f in enumerate(frames):
        ax = fig.add_subplot(1, num_frames, k + 1, projection="3d")
        centre = np.asarray(motions[0])[f, 0]
        half = 1.0
        for m_idx, joints in enumerate(motions):
            pose = np.asarray(joints)[f]
            for chain, colour in zip(KINEMATIC_CHAINS, CHAIN_COLOURS, strict=True):
                pts = pose[list(chain)]
                ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], styles[m_idx % 3], color=colour,
                        lw=2.0 if m_idx == 0 else 1.2)
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(0.0, max(2.0, float(all_pts[:, 2].max())))
        ax.set_box_aspect((1, 1, 1))
        ax.view_init(elev=12, azim=-60)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_zticks([0, 1, 2])
        stamp = f"t = {f / fps:.2f} s" if fps else f"frame {f}"
        ax.set_title(stamp, fontsize=9)
    if labels:
        handles = [plt.Line2D([], [], color="#333333", ls=styles[i % 3])
                   for i in range(len(labels))]
        fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=90, bbox_inches="tight")
    plt.close(fig)
