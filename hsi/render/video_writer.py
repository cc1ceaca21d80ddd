"""Video, GIF, PNG-frame and contact-sheet writers for rendered frames (`(H, W, 3)` uint8 RGB).

`write_video` picks the format from the target:

- `out.mp4`: H.264 (libx264, CRF 18 by default), yuv420p, `+faststart`, through the ffmpeg binary
  of imageio-ffmpeg. Frames are streamed to ffmpeg one at a time, never held in memory. yuv420p
  needs an even width and height: with `odd_size="pad"` (the default) an odd frame is padded by
  one pixel on the right and/or bottom (the edge pixels repeated), so a 161x121 input gives a
  162x122 video; `odd_size="error"` raises instead.
- `out.gif`: Pillow (imageio's GIF backend), looping forever, each frame quantised to its own
  adaptive palette of `colors` colours (2 to 256) as it arrives, so a GIF holds one byte per
  pixel per frame until it is written. GIF delays are whole centiseconds: they alternate so that
  the total stays on time (30 fps: 30, 30, 40 ms, ...; `gif_delays`), at least 20 ms each
  (browsers slow shorter ones down), so above 50 fps a GIF plays slower. Pillow merges identical
  consecutive frames into one longer frame (the duration is kept, the frame count drops).
- a folder (`frames/`, an existing directory, or a path without a suffix) or a pattern
  (`frames/%06d.png`): one PNG per frame, `000000.png`, `000001.png`, ... PNG frames left over
  from an earlier, longer write with the same pattern are removed, so the folder holds exactly
  this sequence.

Every output is atomic: it is written under a temporary name in the target folder and renamed
when complete; on any error (a bad frame midway included) the temporary output is removed and
nothing appears under the final name (an existing file there is left as it was).
"""

from __future__ import annotations

import math
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import suppress
from dataclasses import dataclass
from fractions import Fraction
from itertools import chain
from pathlib import Path
from typing import Any, Literal

import numpy as np

from msq_hsi.atomic import atomic_path

DEFAULT_CRF = 18  # libx264 "visually lossless"; renders are flat-shaded, so files stay small
PNG_PATTERN = "%06d.png"
H264_CODEC = "libx264"  # the static ffmpeg that imageio-ffmpeg bundles always has it

ProgressLike = Callable[[int], Any] | Any  # a callable(count) or anything with .update(n)


class VideoError(ValueError):
    """Frames or a target that cannot be written (or a file that cannot be read back)."""


# -- targets and frame checks ------------------------------------------------------------------
@dataclass(frozen=True)
class _Target:
    kind: Literal["mp4", "gif", "png"]
    path: Path  # the file, or for PNG the folder
    pattern: str = PNG_PATTERN  # PNG only


def _target(path: str | os.PathLike) -> _Target:
    text = os.fspath(path)
    p = Path(text)
    if "%" in p.name:
        if p.suffix.lower() != ".png":
            raise VideoError(f"{text}: a frame pattern must end in .png (e.g. frames/%06d.png)")
        try:
            p.name % 0
        except (TypeError, ValueError):
            raise VideoError(f"{text}: a frame pattern needs one integer field like %06d") from None
        return _Target("png", p.parent, p.name)
    if text.endswith(("/", os.sep)) or p.is_dir() or p.suffix == "":
        return _Target("png", p)
    suffix = p.suffix.lower()
    if suffix in (".mp4", ".gif"):
        return _Target(suffix[1:], p)  # type: ignore[arg-type]
    raise VideoError(f"{text}: unsupported output {p.suffix!r}; write .mp4, .gif, a folder "
                     f"(frames/) or a PNG pattern (frames/%06d.png)")


def output_kind(path: str | os.PathLike) -> str:
    """"mp4", "gif" or "png" (a folder or pattern of frames) for a video target; VideoError for
    anything `write_video` cannot write (checked before any frame is rendered)."""
    return _target(path).kind


def _check_writable(folder: Path) -> None:
    """Raise PermissionError naming `folder` (or its first existing ancestor) if we cannot
    create files there; checked before any frame is consumed."""
    probe = folder
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise NotADirectoryError(f"cannot write into {folder}: {probe} is not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise PermissionError(f"cannot write to folder {probe} (read-only, or not writable by "
                              f"this user)")


def _frames(frames: Iterable[np.ndarray], where: str) -> tuple[np.ndarray, Iterator[np.ndarray]]:
    """The first checked frame and an iterator over all checked frames (the first included);
    every frame must have the first one's size."""
    it = iter(frames)
    first = next(it, None)
    if first is None:
        raise VideoError(f"{where}: no frames to write (zero frames)")
    first = _check_frame(first, 0, None, where)
    size = first.shape[:2]

    def rest() -> Iterator[np.ndarray]:
        for i, frame in enumerate(it, start=1):
            yield _check_frame(frame, i, size, where)

    return first, chain([first], rest())


def _check_frame(frame: Any, index: int, size: tuple[int, int] | None, where: str) -> np.ndarray:
    arr = np.asarray(frame)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise VideoError(f"{where}: frame {index} has shape {arr.shape}; expected (H, W, 3) RGB "
                         f"(or (H, W, 4) RGBA, whose alpha is dropped)")
    if arr.dtype != np.uint8:
        raise VideoError(f"{where}: frame {index} has dtype {arr.dtype}; expected uint8 "
                         f"(convert floats in [0, 1] with (x * 255).round().astype(np.uint8))")
    if arr.shape[0] == 0 or arr.shape[1] == 0:
        raise VideoError(f"{where}: frame {index} is empty ({arr.shape})")
    if size is not None and arr.shape[:2] != size:
        raise VideoError(f"{where}: frame {index} is {arr.shape[1]}x{arr.shape[0]} (WxH) but "
                         f"frame 0 is {size[1]}x{size[0]}; every frame must have the same size")
    return np.ascontiguousarray(arr[..., :3])


def _progress(progress: ProgressLike | None) -> Callable[[int], None]:
    if progress is None:
        return lambda count: None
    if hasattr(progress, "update"):  # tqdm and friends
        return lambda count: progress.update(1)
    if callable(progress):
        return progress
    raise TypeError(f"progress must be a callable(count) or have .update(n), got {progress!r}")


def _fps(fps: Any) -> float:
    try:
        value = float(fps)
    except (TypeError, ValueError):
        value = math.nan
    if not math.isfinite(value) or value <= 0:
        raise VideoError(f"fps must be a positive number, got {fps!r}")
    return value


# -- writers -----------------------------------------------------------------------------------
def write_video(frames: Iterable[np.ndarray], path: str | os.PathLike, fps: float, *,
                quality: float | None = None, progress: ProgressLike | None = None,
                odd_size: Literal["pad", "error"] = "pad", colors: int = 256) -> Path:
    """Write `frames` (each `(H, W, 3)` uint8) to `path` at `fps` frames per second; returns the
    path written (the folder for PNG frames). See the module docstring for the formats.

    `quality`: MP4 only, imageio's scale 1..10 (10 best; maps to CRF 51 * (1 - q / 10));
    None uses CRF 18. `progress`: called after each frame with the number written so far, or
    an object with `.update(1)` (a tqdm bar). `odd_size`: what MP4 does with an odd width or
    height ("pad" one pixel, or "error"). `colors`: GIF palette size per frame.
    Raises VideoError for zero frames, a frame of another shape/size/dtype (naming its index) or
    an unsupported target, and PermissionError naming a folder that cannot be written.
    """
    target = _target(path)
    fps = _fps(fps)
    _check_writable(target.path if target.kind == "png" else target.path.parent)
    first, stream = _frames(frames, os.fspath(path))
    tick = _progress(progress)
    if target.kind == "mp4":
        return _write_mp4(first, stream, target.path, fps, quality, odd_size, tick)
    if target.kind == "gif":
        return _write_gif(stream, target.path, fps, colors, tick)
    return _write_png(stream, target.path, target.pattern, tick)


def _write_mp4(first: np.ndarray, stream: Iterator[np.ndarray], path: Path, fps: float,
               quality: float | None, odd_size: str, tick: Callable[[int], None]) -> Path:
    import imageio_ffmpeg

    h, w = first.shape[:2]
    pad = (h % 2, w % 2)
    if any(pad) and odd_size != "pad":
        raise VideoError(f"{path}: frames are {w}x{h}; H.264 yuv420p needs an even width and "
                         f"height (crop or pad them, or pass odd_size='pad')")
    params = ["-movflags", "+faststart", "-f", "mp4"]  # -f: the temporary name has no .mp4
    if quality is None:
        params = ["-crf", str(DEFAULT_CRF), "-preset", "medium", *params]
    with atomic_path(path) as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp), (w + pad[1], h + pad[0]), fps=Fraction(fps).limit_denominator(1001),
            codec=H264_CODEC, pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=quality,
            macro_block_size=1, ffmpeg_log_level="error", output_params=params)
        writer.send(None)
        try:
            for count, frame in enumerate(stream, start=1):
                if any(pad):
                    frame = np.pad(frame, ((0, pad[0]), (0, pad[1]), (0, 0)), mode="edge")
                writer.send(frame)
                tick(count)
        except BaseException:
            with suppress(Exception):  # keep the first error, not one from stopping ffmpeg
                writer.close()  # the partial temporary file is then removed by atomic_path
            raise
        writer.close()
    return path


def gif_delays(count: int, fps: float) -> list[int]:
    """Per-frame GIF delays in ms for `count` frames at `fps`: whole centiseconds chosen so the
    running total stays on the true times (30 fps gives 30, 30, 40, ...), at least 20 ms."""
    return [_gif_delay(k, fps) for k in range(count)]


def _gif_delay(k: int, fps: float) -> int:
    return 10 * max(2, round(100.0 * (k + 1) / fps) - round(100.0 * k / fps))


def _write_gif(stream: Iterator[np.ndarray], path: Path, fps: float, colors: int,
               tick: Callable[[int], None]) -> Path:
    # Pillow (imageio's GIF backend) directly: per-frame delays while streaming need it
    from PIL import Image

    if not 2 <= int(colors) <= 256:
        raise VideoError(f"{path}: colors must be from 2 to 256, got {colors}")

    def images() -> Iterator[Any]:
        for count, frame in enumerate(stream, start=1):
            image = Image.fromarray(frame).quantize(colors=int(colors))  # own adaptive palette
            image.info["duration"] = _gif_delay(count - 1, fps)
            tick(count)
            yield image

    frames = images()
    first = next(frames)
    with atomic_path(path) as tmp:
        first.save(tmp, format="GIF", save_all=True, append_images=frames, loop=0)
    return path


def _pattern_regex(pattern: str) -> re.Pattern[str]:
    head, _, tail = pattern.partition("%")
    tail = re.sub(r"^0?\d*d", "", tail)
    return re.compile(re.escape(head) + r"(\d+)" + re.escape(tail) + r"\Z")


def _write_png(stream: Iterator[np.ndarray], folder: Path, pattern: str,
               tick: Callable[[int], None]) -> Path:
    import imageio.v3 as iio

    existed = folder.is_dir()
    # a fresh folder is built beside the target and renamed in one step; into an existing
    # folder, frames are built in a hidden subfolder and then moved in one file at a time
    folder.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".part",
                                 dir=folder if existed else folder.parent))
    try:
        count = 0
        for count, frame in enumerate(stream, start=1):
            iio.imwrite(work / (pattern % (count - 1)), frame, extension=".png")
            tick(count)
        if not existed:
            os.rename(work, folder)
            return folder
        for k in range(count):
            os.replace(work / (pattern % k), folder / (pattern % k))
        regex = _pattern_regex(pattern)
        for old in folder.iterdir():
            match = regex.match(old.name)
            if match and int(match.group(1)) >= count and old.is_file():
                old.unlink()  # a frame of an earlier, longer sequence
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return folder


# -- reading back ------------------------------------------------------------------------------
def read_video_info(path: str | os.PathLike) -> dict[str, Any]:
    """`{"frames", "width", "height", "fps"}` of an MP4 (frames counted by decoding them all with
    imageio's ffmpeg plugin), a GIF (decoded with Pillow; fps = frames / total delay) or a PNG
    folder / pattern written by `write_video` (fps None)."""
    import imageio.v3 as iio

    target = _target(path)
    if target.kind == "png":
        regex = _pattern_regex(target.pattern)
        files = sorted(p for p in target.path.glob("*") if regex.match(p.name))
        if not files:
            raise VideoError(f"{path}: no PNG frames matching {target.pattern}")
        h, w = iio.imread(files[0]).shape[:2]
        return {"frames": len(files), "width": int(w), "height": int(h), "fps": None}
    if not target.path.is_file():
        raise FileNotFoundError(f"video not found: {target.path}")
    if target.kind == "gif":  # fps from the total of the per-frame delays
        from PIL import Image

        with Image.open(target.path) as gif:
            delays = []
            for k in range(gif.n_frames):
                gif.seek(k)  # decodes the frame
                delays.append(gif.info.get("duration", 0))
            return {"frames": len(delays), "width": gif.width, "height": gif.height,
                    "fps": 1000.0 * len(delays) / sum(delays) if sum(delays) else None}
    frames, shape = 0, (0, 0)
    for frame in iio.imiter(target.path, plugin="FFMPEG"):
        frames, shape = frames + 1, frame.shape[:2]
    fps = float(iio.immeta(target.path, plugin="FFMPEG")["fps"])
    return {"frames": frames, "width": int(shape[1]), "height": int(shape[0]), "fps": fps}


# -- contact sheets ----------------------------------------------------------------------------
def pick_keyframes(num_frames: int, k: int) -> np.ndarray:
    """`k` evenly spaced frame indices `(k,)` of `num_frames`, the first and last included (all
    frames when k >= num_frames; [0] when k == 1)."""
    if num_frames < 1 or k < 1:
        raise ValueError(f"pick_keyframes needs num_frames >= 1 and k >= 1, got {num_frames}, {k}")
    if k >= num_frames:
        return np.arange(num_frames)
    if k == 1:
        return np.zeros(1, dtype=np.int64)
    return np.unique(np.floor(np.linspace(0, num_frames - 1, k) + 0.5).astype(np.int64))


@dataclass(frozen=True)
class SheetLayout:
    """Pixel layout of a contact sheet: a `title_h` band on top, then `rows` x `cols` cells, each
    a `cell_w` x `cell_h` frame over a `label_h` caption strip, `gap` pixels around every cell."""

    rows: int
    cols: int
    cell_w: int
    cell_h: int
    label_h: int
    title_h: int
    gap: int

    @property
    def width(self) -> int:
        return self.cols * self.cell_w + (self.cols + 1) * self.gap

    @property
    def height(self) -> int:
        return self.title_h + self.rows * (self.cell_h + self.label_h) + (self.rows + 1) * self.gap

    def origin(self, i: int) -> tuple[int, int]:
        """Top-left `(x, y)` of cell `i`'s frame (row-major)."""
        r, c = divmod(i, self.cols)
        return (self.gap + c * (self.cell_w + self.gap),
                self.title_h + self.gap + r * (self.cell_h + self.label_h + self.gap))


def sheet_layout(num: int, frame_hw: tuple[int, int], cols: int = 4, *, title: bool = False,
                 labels: bool = True, scale: float = 1.0) -> SheetLayout:
    """The layout `contact_sheet` uses for `num` frames of size `frame_hw` (before `scale`);
    `cols` is capped at `num` so a short sheet has no empty columns."""
    if num < 1 or cols < 1:
        raise ValueError(f"a contact sheet needs >= 1 frame and >= 1 column, got {num}, {cols}")
    cols = min(cols, num)
    cell_h, cell_w = (max(1, round(s * scale)) for s in frame_hw)
    text = max(14, round(0.07 * cell_h))  # label font size in pixels
    return SheetLayout(rows=-(-num // cols), cols=cols, cell_w=cell_w, cell_h=cell_h,
                       label_h=round(1.6 * text) if labels else 0,
                       title_h=round(2.2 * text) if title else 0, gap=max(4, text // 2))


def _font(size: int, bold: bool = False) -> Any:
    from PIL import ImageFont

    try:  # matplotlib (a dependency) ships DejaVu Sans; PIL's own default is a fallback
        from matplotlib import font_manager

        props = font_manager.FontProperties(family="DejaVu Sans",
                                            weight="bold" if bold else "normal")
        return ImageFont.truetype(font_manager.findfont(props, fallback_to_default=True), size)
    except Exception:
        return ImageFont.load_default(size)


def _fit(draw: Any, text: str, font: Any, width: int) -> str:
    """`text`, shortened with an ellipsis until it fits in `width` pixels."""
    if draw.textlength(text, font=font) <= width:
        return text
    while text and draw.textlength(text + "\u2026", font=font) > width:
        text = text[:-1]
    return text + "\u2026"


def contact_sheet(frames: Sequence[np.ndarray], times: Sequence[float] | None,
                  path: str | os.PathLike, cols: int = 4, *, title: str | None = None,
                  labels: Sequence[str] | None = None, scale: float = 1.0) -> Path:
    """Write a PNG grid of `frames` (row-major, `cols` per row), each captioned with its time
    stamp ("t = 1.23 s") and/or its label, under an optional `title`; returns the path.

    Frames are pasted at `scale` times their size (1.0: pixel for pixel) on white, text in DejaVu
    Sans; the geometry is `sheet_layout(len(frames), frame size, cols, ...)`. Long captions are
    cut with an ellipsis. Written atomically. Pick the frames with `pick_keyframes`.
    """
    from PIL import Image, ImageDraw

    path = Path(path)
    if path.suffix.lower() != ".png":
        raise VideoError(f"{path}: a contact sheet is written as .png")
    if len(frames) == 0:
        raise VideoError(f"{path}: no frames for the contact sheet")
    for name, seq in (("times", times), ("labels", labels)):
        if seq is not None and len(seq) != len(frames):
            raise VideoError(f"{path}: {len(seq)} {name} for {len(frames)} frames")
    _check_writable(path.parent)
    first, stream = _frames(frames, os.fspath(path))
    captions = []
    for i in range(len(frames)):
        parts = [str(labels[i])] if labels is not None and labels[i] else []
        if times is not None:
            parts.append(f"t = {float(times[i]):.2f} s")
        captions.append("  \u00b7  ".join(parts))
    layout = sheet_layout(len(frames), first.shape[:2], cols, title=bool(title),
                          labels=any(captions), scale=scale)
    sheet = Image.new("RGB", (layout.width, layout.height), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    font = _font(max(14, round(0.07 * layout.cell_h)))
    for i, frame in enumerate(stream):
        image = Image.fromarray(frame)
        if image.size != (layout.cell_w, layout.cell_h):
            image = image.resize((layout.cell_w, layout.cell_h), Image.Resampling.LANCZOS)
        x, y = layout.origin(i)
        sheet.paste(image, (x, y))
        if captions[i]:
            draw.text((x + 2, y + layout.cell_h + layout.label_h // 2),
                      _fit(draw, captions[i], font, layout.cell_w - 4), font=font,
                      fill=(40, 40, 40), anchor="lm")
    if title:
        bold = _font(round(0.6 * layout.title_h), bold=True)
        draw.text((layout.gap, layout.gap // 2 + layout.title_h // 2),
                  _fit(draw, title, bold, layout.width - 2 * layout.gap), font=bold,
                  fill=(0, 0, 0), anchor="lm")
    with atomic_path(path) as tmp:
        sheet.save(tmp, format="PNG", optimize=False)
    return path
