"""A picture of an affordance map: the scene's points coloured by each channel, from above and
from three-quarter view, the target outlined, so a user can judge a map by looking at it.

`render_map(points_xyz, amap, out, target_xyz=None, title="")`: a PNG of 2 rows (top-down,
three-quarter) x 6 columns (pelvis, left foot, right foot, neck, left wrist, right wrist), each
panel the points coloured by that channel (viridis, 0 to 1), the target outlined in red
(top-down: its footprint's convex hull; three-quarter: its points, faint) and, top-down, the
argmax point of the channel marked with a cross. matplotlib (Agg), written atomically.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from msq_hsi.atomic import atomic_path

CHANNELS = ("pelvis", "left foot", "right foot", "neck", "left wrist", "right wrist")


def render_map(xyz: np.ndarray, amap: np.ndarray, out: str | os.PathLike,
               target_xyz: np.ndarray | None = None, title: str = "",
               point_size: float = 2.0, dpi: int = 90) -> Path:
    """Write the PNG of the module docstring; returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xyz, amap = np.asarray(xyz, float), np.asarray(amap, float)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or amap.shape != (len(xyz), len(CHANNELS)):
        raise ValueError(f"render_map: expected points (N, 3) and a map (N, 6), got "
                         f"{xyz.shape} and {amap.shape}")
    fig = plt.figure(figsize=(3.0 * len(CHANNELS), 6.4))
    order = np.argsort(xyz[:, 2])  # top-down: higher points drawn last, on top
    for c, name in enumerate(CHANNELS):
        ax = fig.add_subplot(2, len(CHANNELS), c + 1)
        ax.scatter(xyz[order, 0], xyz[order, 1], c=amap[order, c], s=point_size,
                   cmap="viridis", vmin=0.0, vmax=1.0, linewidths=0)
        if target_xyz is not None and len(target_xyz):
            # a line round the target's footprint, so its own points keep their colours
            ring = _footprint(target_xyz[:, :2])
            ax.plot(ring[:, 0], ring[:, 1], color="red", lw=1.2)
        k = int(np.argmax(amap[:, c]))
        ax.plot(xyz[k, 0], xyz[k, 1], "x", color="white", ms=9, mew=2.5)
        ax.plot(xyz[k, 0], xyz[k, 1], "x", color="black", ms=7, mew=1.2)
        ax.set_aspect("equal")
        ax.set_title(f"{name} (top)", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax3 = fig.add_subplot(2, len(CHANNELS), len(CHANNELS) + c + 1, projection="3d")
        ax3.scatter(xyz[:, 0], xyz[:, 1], xyz[:, 2], c=amap[:, c], s=point_size * 0.6,
                    cmap="viridis", vmin=0.0, vmax=1.0, linewidths=0, depthshade=False)
        if target_xyz is not None and len(target_xyz):
            ax3.scatter(target_xyz[:, 0], target_xyz[:, 1], target_xyz[:, 2], s=point_size,
                        c="red", linewidths=0, alpha=0.25, depthshade=False)
        ax3.view_init(elev=35, azim=-60)
        ax3.set_box_aspect((np.ptp(xyz[:, 0]) or 1, np.ptp(xyz[:, 1]) or 1,
                            max(np.ptp(xyz[:, 2]), 0.5)))
        ax3.set_axis_off()
        ax3.set_title(f"{name} (three-quarter)", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    out = Path(out)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    plt.close(fig)
    return out


def _footprint(xy: np.ndarray) -> np.ndarray:
    """The closed convex hull `(K + 1, 2)` of points `(M, 2)` (the points themselves when fewer
    than 3 or all on a line)."""
    from scipy.spatial import ConvexHull, QhullError

    if len(xy) < 3:
        return np.vstack([xy, xy[:1]])
    try:
        hull = ConvexHull(xy)
    except QhullError:
        return np.vstack([xy, xy[:1]])
    ring = xy[hull.vertices]
    return np.vstack([ring, ring[:1]])
