"""Skeleton videos of motions: an MP4 of joints `(T, 22, 3)` (z-up, metres) drawn with
matplotlib (3-D, camera following the pelvis) and encoded by imageio-ffmpeg (H.264), written
atomically. Scene videos are `hsi.render.renderer`'s job; this is for quick looks at `msq`
outputs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from msq.motion import validate_fps, validate_joints
from msq.plot import CHAIN_COLOURS
from msq.skeleton import KINEMATIC_CHAINS
from msq_hsi.atomic import atomic_path


def render_frames(joints: np.ndarray, *, size: int = 320, title: str = "",
                  half_extent: float = 1.2) -> np.ndarray:
    """Joints `(T, 22, 3)` -> RGB frames `(T, size, size, 3)` uint8 (size rounded up to a
    multiple of 16, which H.264 wants)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    joints = validate_joints(joints)
    size = -(-int(size) // 16) * 16
    dpi = 80
    fig = plt.figure(figsize=(size / dpi, size / dpi), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    ax.view_init(elev=15, azim=-60)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_zticks([])
    if title:
        ax.set_title(title[:60], fontsize=8)
    lines = [ax.plot([], [], [], color=c, lw=2)[0] for c in CHAIN_COLOURS]
    top = max(2.0, float(joints[..., 2].max()))
    frames = np.empty((len(joints), size, size, 3), dtype=np.uint8)
    for t, pose in enumerate(joints):
        for line, chain in zip(lines, KINEMATIC_CHAINS, strict=True):
            pts = pose[list(chain)]
            line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
        cx, cy = pose[0, 0], pose[0, 1]
        ax.set_xlim(cx - half_extent, cx + half_extent)
        ax.set_ylim(cy - half_extent, cy + half_extent)
        ax.set_zlim(0.0, top)
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        frames[t] = rgba[:size, :size, :3]
    plt.close(fig)
    return frames


def write_video(joints: np.ndarray, path: str | os.PathLike, fps: float, *, size: int = 320,
                title: str = "") -> Path:
    """Write an MP4 of `joints` `(T, 22, 3)` at `fps` to `path` (atomically: nothing under the
    final name unless the whole file was encoded)."""
    import imageio_ffmpeg

    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise ValueError(f"{path}: expected a .mp4 file name")
    fps = validate_fps(fps, where="video fps")
    frames = render_frames(joints, size=size, title=title)
    with atomic_path(path) as tmp:
        # the temporary name ends in .part, so the container is named for ffmpeg explicitly
        writer = imageio_ffmpeg.write_frames(
            str(tmp), (frames.shape[2], frames.shape[1]), fps=fps, codec="libx264",
            pix_fmt_out="yuv420p", macro_block_size=16, output_params=["-f", "mp4"])
        writer.send(None)  # start the generator (ffmpeg)
        try:
            for frame in frames:
                writer.send(np.ascontiguousarray(frame))
        finally:
            writer.close()
    return path
