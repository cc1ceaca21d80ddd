"""The 2-D overlays `hsi.render.renderer` draws on each rendered frame: the pelvis trail and the
optional skeleton (depth-tested against the rendered depth, so furniture hides them), the time
stamp and the caption band with the motion's text; and the font they are drawn in. PIL is imported
only when something is drawn.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from hsi.render.cameras import BODY_PAD, CameraTrack
from msq.skeleton import PARENTS

if TYPE_CHECKING:
    from hsi.render.config import RenderConfig, RenderJob


@lru_cache(maxsize=8)
def font(size: int) -> Any:
    """A PIL font `size` px tall: DejaVu Sans (shipped with matplotlib), else PIL's own."""
    from PIL import ImageFont

    try:  # matplotlib (a dependency) ships DejaVu Sans
        from matplotlib import font_manager

        return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)
    except Exception:  # noqa: BLE001 - any font problem: PIL's built-in font
        return ImageFont.load_default(size)


def polyline(draw: Any, pts: np.ndarray, track: CameraTrack, t: int, zbuf: np.ndarray,
             colour: tuple[int, ...], width: int, slack: float, znear: float, sub: int = 4,
             ) -> None:
    """Draw the 3-D polyline `pts` `(N, 3)` where it is not hidden: each of its pieces (every
    segment cut in `sub`) is drawn if its midpoint is no deeper than the depth buffer + slack
    and it lies beyond the camera's near plane `znear` (m)."""
    if len(pts) < 2:
        return
    f = np.linspace(0, 1, sub + 1)[:-1, None]
    dense = np.concatenate([(pts[:-1, None] + f * (pts[1:] - pts[:-1])[:, None]).reshape(-1, 3),
                            pts[-1:]])
    uv, z = track.project(dense, t)
    mid_uv, mid_z = (uv[1:] + uv[:-1]) / 2, (z[1:] + z[:-1]) / 2
    h, w = zbuf.shape
    col, row = np.floor(mid_uv[:, 0]).astype(int), np.floor(mid_uv[:, 1]).astype(int)
    inside = (mid_z > znear) & (col >= 0) & (col < w) & (row >= 0) & (row < h) & (z[1:] > znear) \
        & (z[:-1] > znear)
    buf = zbuf[np.clip(row, 0, h - 1), np.clip(col, 0, w - 1)]
    visible = inside & ((buf == 0) | (mid_z <= buf + slack))
    edges = np.flatnonzero(np.diff(np.concatenate([[0], visible.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):  # runs of visible pieces
        draw.line([tuple(p) for p in uv[start:stop + 1]], fill=colour, width=width, joint="curve")


def caption_layer(text: str, w: int, h: int, cfg: RenderConfig) -> tuple[int, np.ndarray,
                                                                         np.ndarray] | None:
    """(top row, premultiplied RGB `(b, W, 3)`, 1 - alpha `(b, W, 1)`) of the caption band."""
    from PIL import Image, ImageDraw

    if not (cfg.caption and text.strip()):
        return None
    size = max(9, round(h / 22))
    face, lines, words = font(size), [], text.split()
    probe = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    for word in words:  # greedy word wrap, at most 3 lines
        if lines and probe.textlength(f"{lines[-1]} {word}", font=face) <= w - 2 * size:
            lines[-1] += f" {word}"
        else:
            lines.append(word)
    lines = lines[:3]
    band_h = min(h, round(len(lines) * size * 1.3 + size * 0.8))
    band = Image.new("RGBA", (w, band_h), tuple(round(255 * c) for c in cfg.colours.caption_band))
    draw = ImageDraw.Draw(band)
    fill = tuple(round(255 * c) for c in cfg.colours.caption_text) + (255,)
    for i, line in enumerate(lines):
        draw.text((w / 2, size * 0.4 + i * size * 1.3), line, font=face, fill=fill, anchor="ma")
    arr = np.asarray(band).astype(np.float32) / 255
    return h - band_h, arr[..., :3] * arr[..., 3:] * 255, 1 - arr[..., 3:]


def _rgb8(c: Sequence[float]) -> tuple[int, int, int]:
    return tuple(int(round(255 * float(v))) for v in c[:3])  # type: ignore[return-value]


def draw_overlays(img: np.ndarray, depth: np.ndarray, job: RenderJob, t: int, znear: float,
                  ) -> np.ndarray:
    """The frame `(H, W, 3)` with trails, skeletons, time stamp and caption drawn on it (`depth`:
    the frame's depth buffer, m, 0 = nothing; `znear`: the camera's near plane, m)."""
    from PIL import Image, ImageDraw

    cfg = job.cfg
    if cfg.trail or cfg.skeleton or cfg.timestamp:
        im = Image.fromarray(img)
        draw = ImageDraw.Draw(im)
        lw = max(1, round(min(img.shape[:2]) / 160))
        trail_c = (_rgb8(cfg.colours.trail), _rgb8(cfg.colours.gt_trail))
        for i, joints in enumerate(job.joints):
            if cfg.trail:
                polyline(draw, joints[:t + 1, 0], job.track, t, depth, trail_c[min(i, 1)],
                         lw + 1, 0.05, znear)
            if cfg.skeleton:
                for j, p in enumerate(PARENTS):
                    if p >= 0:
                        polyline(draw, joints[t, [p, j]], job.track, t, depth,
                                 _rgb8(cfg.colours.skeleton), lw, BODY_PAD, znear)
        if cfg.timestamp:
            size = max(9, round(img.shape[0] / 26))
            draw.text((size // 2, size // 3), f"t = {t / job.fps:.2f} s", font=font(size),
                      fill=(255, 255, 255), stroke_width=max(1, size // 10), stroke_fill=(0, 0, 0))
        img = np.asarray(im)
    if job.caption is not None:
        top, rgb, keep = job.caption
        img = img.copy()
        img[top:] = (img[top:] * keep + rgb + 0.5).astype(np.uint8)
    return img
