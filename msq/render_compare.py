"""Side-by-side skeleton video of a motion and its reconstruction: original on the left,
reconstruction on the right, one camera for both (it follows the original's pelvis, so a drift of
the reconstruction's root shows as an offset), a frame counter and the MPJPE in the title.

`compare_frames` yields the RGB frames (pure rendering, for tests and other writers);
`render_compare` streams them to an H.264 MP4 through imageio-ffmpeg, written atomically.
The title and panel labels live in a header band of `HEADER_FRACTION` of the height; below it the
two halves are the same drawing of their motion, so identical inputs give identical halves.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path

import numpy as np

from msq.motion import validate_fps, validate_joints
from msq.skeleton import KINEMATIC_CHAINS
from msq_hsi.atomic import atomic_path

CHAIN_COLOURS = ("#d62728", "#1f77b4", "#333333", "#ff7f0e", "#2ca02c")
HEADER_FRACTION = 0.14  # top share of the frame holding the title and panel labels


@dataclass(frozen=True)
class CompareStyle:
    """Look of the comparison video. `width` and `height` are pixels (even, for yuv420p)."""

    width: int = 960
    height: int = 560
    half_extent: float = 1.1   # metres shown either side of the pelvis, horizontally
    elev: float = 12.0         # camera elevation, degrees
    azim: float = -60.0        # camera azimuth, degrees
    line_width: float = 2.5
    crf: int = 20              # H.264 quality (lower = better)


def per_frame_mpjpe(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`(T,)` mean joint distance in mm between joints `a`, `b` `(T, 22, 3)` metres."""
    return np.linalg.norm(np.asarray(a, np.float64) - np.asarray(b, np.float64),
                          axis=-1).mean(-1) * 1000.0


def _check_pair(original: np.ndarray, recon: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = validate_joints(original, where="render_compare: original")
    b = validate_joints(recon, where="render_compare: reconstruction")
    if a.shape != b.shape:
        raise ValueError(f"render_compare: original has shape {a.shape} and reconstruction "
                         f"{b.shape}; expected the same number of frames")
    return a, b


def compare_frames(original: np.ndarray, recon: np.ndarray, *, fps: float,
                   style: CompareStyle = CompareStyle(), title: str = "",
                   labels: tuple[str, str] = ("original", "reconstruction"),
                   ) -> Iterator[np.ndarray]:
    """Yield one `(height, width, 3)` uint8 frame per frame of joints `original` and `recon`
    (each `(T, 22, 3)`, metres, z-up). The title line shows `title`, the frame counter, the time,
    and the MPJPE of that frame and of the whole motion."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a, b = _check_pair(original, recon)
    fps = validate_fps(fps, where="render_compare: fps")
    if style.width % 2 or style.height % 2:
        raise ValueError(f"render_compare: frame size {style.width}x{style.height}; H.264 "
                         "yuv420p needs an even width and height")
    err = per_frame_mpjpe(a, b)
    top = max(2.0, float(np.concatenate([a[..., 2], b[..., 2]]).max()) + 0.1)
    dpi = 100
    fig = plt.figure(figsize=(style.width / dpi, style.height / dpi), dpi=dpi)
    body = 1.0 - HEADER_FRACTION
    font = max(6.0, 11.0 * style.width / 960)
    axes, lines = [], []
    for k, (joints, label) in enumerate(((a, labels[0]), (b, labels[1]))):
        # exact half-width rectangles, so the two drawings sit at the same pixel offsets
        ax = fig.add_axes((0.5 * k, 0.0, 0.5, body), projection="3d")
        ax.view_init(elev=style.elev, azim=style.azim)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_zticks([])
        ax.set_zlim(0.0, top)
        chains = [ax.plot([], [], [], "-", color=c, lw=style.line_width)[0]
                  for c in CHAIN_COLOURS[:len(KINEMATIC_CHAINS)]]
        axes.append(ax)
        lines.append((joints, chains))
        fig.text(0.25 + 0.5 * k, 1.0 - 0.75 * HEADER_FRACTION, label, ha="center", fontsize=font)
    head = fig.text(0.5, 1.0 - 0.3 * HEADER_FRACTION, "", ha="center", fontsize=font)
    try:
        for f in range(len(a)):
            centre = a[f, 0]
            for ax in axes:
                ax.set_xlim(centre[0] - style.half_extent, centre[0] + style.half_extent)
                ax.set_ylim(centre[1] - style.half_extent, centre[1] + style.half_extent)
            for joints, chains in lines:
                for chain, line in zip(KINEMATIC_CHAINS, chains, strict=True):
                    pts = joints[f, list(chain)]
                    line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])
            prefix = f"{title} | " if title else ""
            head.set_text(f"{prefix}frame {f + 1}/{len(a)} ({f / fps:.2f} s) | MPJPE "
                          f"{err[f]:.1f} mm this frame, {err.mean():.1f} mm overall")
            fig.canvas.draw()
            yield np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    finally:
        plt.close(fig)


def render_compare(original: np.ndarray, recon: np.ndarray, path: str | os.PathLike, *,
                   fps: float, style: CompareStyle = CompareStyle(), title: str = "") -> Path:
    """Write the side-by-side MP4 of `compare_frames` to `path` (atomically: a failed render
    leaves no file under that name). Returns the path."""
    import imageio_ffmpeg

    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise ValueError(f"render_compare: {path}: expected an .mp4 file name")
    fps = validate_fps(fps, where="render_compare: fps")
    frames = compare_frames(original, recon, fps=fps, style=style, title=title)
    with atomic_path(path) as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp), (style.width, style.height), fps=Fraction(fps).limit_denominator(1001),
            codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p", macro_block_size=1,
            ffmpeg_log_level="error",
            # -f: the temporary name has no .mp4 suffix for ffmpeg to guess the format from
            output_params=["-crf", str(style.crf), "-movflags", "+faststart", "-f", "mp4"])
        writer.send(None)
        try:
            for frame in frames:
                writer.send(np.ascontiguousarray(frame))
        finally:
            writer.close()
    return path
