"""hsi.render.video_writer: MP4 / GIF / PNG writers read back, atomicity on failure, contact
sheets."""

from __future__ import annotations

import os

import imageio.v3 as iio
import numpy as np
import pytest
from PIL import Image

from hsi.render import video_writer as video
from hsi.render.video_writer import (
    VideoError,
    contact_sheet,
    pick_keyframes,
    read_video_info,
    sheet_layout,
    write_video,
)


def moving_block(n: int, h: int = 120, w: int = 160):
    """Frames with a white block whose left edge sits at x = 4 * i (so order is checkable) on a
    background whose red channel changes with i (so no two frames are equal)."""
    for i in range(n):
        frame = np.zeros((h, w, 3), np.uint8)
        frame[..., 0] = 40 + 5 * i
        frame[..., 2] = 90
        frame[h // 4: h // 2, 4 * i: 4 * i + 24] = 255
        yield frame


def block_x(frame: np.ndarray) -> int:
    """Left edge of the white block in a decoded frame."""
    bright = frame[frame.shape[0] // 3, :, 1] > 128
    return int(np.argmax(bright))


def listing(folder) -> list[str]:
    return sorted(os.listdir(folder))


def test_mp4_reads_back_with_exact_count_size_fps_and_order(tmp_path):
    path = write_video(moving_block(30), tmp_path / "clip.mp4", fps=24)
    assert path == tmp_path / "clip.mp4"
    assert read_video_info(path) == {"frames": 30, "width": 160, "height": 120, "fps": 24.0}
    decoded = list(iio.imiter(path, plugin="FFMPEG"))
    assert [block_x(f) for f in decoded] == [4 * i for i in range(30)]
    # lossy but close: CRF 18 on flat colours
    first = next(moving_block(1)).astype(float)
    assert np.abs(decoded[0].astype(float) - first).mean() < 3.0
    assert listing(tmp_path) == ["clip.mp4"]  # no temporary left


def test_mp4_fractional_fps_and_quality(tmp_path):
    path = write_video(moving_block(12), tmp_path / "ntsc.mp4", fps=29.97, quality=3)
    info = read_video_info(path)
    assert info["frames"] == 12 and abs(info["fps"] - 29.97) < 1e-6


def test_mp4_streams_frames_one_at_a_time(tmp_path):
    events = []

    def frames():
        for i, frame in enumerate(moving_block(6)):
            events.append(("made", i))
            yield frame

    write_video(frames(), tmp_path / "s.mp4", 10, progress=lambda n: events.append(("sent", n)))
    # each frame is sent on before the next one is asked for
    assert events == [e for i in range(6) for e in (("made", i), ("sent", i + 1))]


def test_mp4_odd_size_is_padded_or_refused(tmp_path):
    src = list(moving_block(5, h=121, w=161))
    path = write_video(src, tmp_path / "odd.mp4", 30)
    info = read_video_info(path)
    assert (info["width"], info["height"], info["frames"]) == (162, 122, 5)
    frame = next(iter(iio.imiter(path, plugin="FFMPEG")))
    assert np.abs(frame[:121, :161].astype(float) - src[0]).mean() < 3.0
    with pytest.raises(VideoError, match="even width and height"):
        write_video(src, tmp_path / "refused.mp4", 30, odd_size="error")
    assert not (tmp_path / "refused.mp4").exists()


def test_gif_frame_count_size_and_delay(tmp_path):
    path = write_video(moving_block(30), tmp_path / "clip.gif", fps=20, colors=64)
    assert read_video_info(path) == {"frames": 30, "width": 160, "height": 120, "fps": 20.0}
    frames = iio.imread(path, index=None, plugin="pillow")
    assert [block_x(f) for f in frames] == [4 * i for i in range(30)]
    # 30 fps is not a whole number of centiseconds: delays alternate and the total is on time
    assert video.gif_delays(6, 30) == [30, 40, 30, 30, 40, 30]
    info = read_video_info(write_video(moving_block(30), tmp_path / "b.gif", 30))
    assert info["frames"] == 30 and info["fps"] == pytest.approx(30.0)
    with Image.open(tmp_path / "b.gif") as gif:
        assert gif.info.get("loop") == 0  # loops forever
        assert len(gif.getpalette()) // 3 <= 256
    with Image.open(path) as gif:
        assert len(gif.getpalette()) // 3 <= 64
    with pytest.raises(VideoError, match="colors must be from 2 to 256"):
        write_video(moving_block(3), tmp_path / "c.gif", 24, colors=1000)


def test_png_folder_and_pattern(tmp_path):
    folder = write_video(moving_block(30), str(tmp_path / "frames") + "/", 24)
    assert listing(folder) == [f"{i:06d}.png" for i in range(30)]
    assert read_video_info(folder) == {"frames": 30, "width": 160, "height": 120, "fps": None}
    assert block_x(iio.imread(folder / "000007.png")) == 28
    # rewriting a shorter sequence into the same folder leaves exactly that sequence
    (folder / "notes.txt").write_text("kept")
    write_video(moving_block(4), folder, 24)
    assert listing(folder) == [f"{i:06d}.png" for i in range(4)] + ["notes.txt"]
    out = write_video(moving_block(3), tmp_path / "pat" / "img_%04d.png", 24)
    assert listing(out) == ["img_0000.png", "img_0001.png", "img_0002.png"]
    assert read_video_info(tmp_path / "pat" / "img_%04d.png")["frames"] == 3


def bad_midway(n_good: int, bad: np.ndarray | Exception):
    frames = list(moving_block(n_good))
    yield from frames
    if isinstance(bad, Exception):
        raise bad
    yield bad


@pytest.mark.parametrize("target", ["clip.mp4", "clip.gif", "frames/"])
def test_bad_frame_midway_leaves_nothing(tmp_path, target):
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(VideoError, match="frame 10 is 80x60"):
        write_video(bad_midway(10, np.zeros((60, 80, 3), np.uint8)), str(out / target), 24)
    assert listing(out) == []  # neither the final name nor a temporary
    with pytest.raises(VideoError, match="frame 10 has dtype float32"):
        write_video(bad_midway(10, np.zeros((120, 160, 3), np.float32)), str(out / target), 24)
    assert listing(out) == []


@pytest.mark.parametrize("target", ["clip.mp4", "clip.gif", "frames"])
def test_error_in_the_frame_source_keeps_the_old_output(tmp_path, target):
    path = write_video(moving_block(5), tmp_path / target, 24)
    before = listing(tmp_path) + (listing(path) if path.is_dir() else [])
    with pytest.raises(RuntimeError, match="renderer died"):
        write_video(bad_midway(8, RuntimeError("renderer died")), tmp_path / target, 24)
    after = listing(tmp_path) + (listing(path) if path.is_dir() else [])
    assert after == before
    assert read_video_info(path)["frames"] == 5


def test_zero_frames_and_bad_arguments(tmp_path):
    with pytest.raises(VideoError, match="zero frames"):
        write_video([], tmp_path / "a.mp4", 24)
    with pytest.raises(VideoError, match="zero frames"):
        write_video(iter(()), tmp_path / "a.gif", 24)
    with pytest.raises(VideoError, match="unsupported output '.avi'"):
        write_video(moving_block(2), tmp_path / "a.avi", 24)
    with pytest.raises(VideoError, match="fps must be a positive number"):
        write_video(moving_block(2), tmp_path / "a.mp4", 0)
    with pytest.raises(VideoError, match=r"frame 0 has shape \(120, 160\)"):
        write_video([np.zeros((120, 160), np.uint8)], tmp_path / "a.mp4", 24)
    assert listing(tmp_path) == []


def test_read_only_folder_is_named(tmp_path, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    if os.geteuid() == 0:  # root writes anywhere; pretend the folder is read-only
        real = os.access
        monkeypatch.setattr(video.os, "access",
                            lambda p, mode: False if os.fspath(p) == os.fspath(locked)
                            else real(p, mode))
    else:
        locked.chmod(0o555)
    try:
        for target in ("a.mp4", "a.gif", "frames/", "deeper/still/a.mp4"):
            with pytest.raises(PermissionError, match=str(locked)):
                write_video(moving_block(2), str(locked / target), 24)
        with pytest.raises(PermissionError, match=str(locked)):
            contact_sheet(list(moving_block(2)), None, locked / "sheet.png")
    finally:
        locked.chmod(0o755)
    assert listing(locked) == []


def test_progress_accepts_a_tqdm_like_bar(tmp_path):
    class Bar:
        n = 0

        def update(self, k):
            self.n += k

    bar = Bar()
    write_video(moving_block(7), tmp_path / "frames", 24, progress=bar)
    assert bar.n == 7


def test_pick_keyframes():
    idx = pick_keyframes(100, 8)
    assert idx[0] == 0 and idx[-1] == 99 and len(idx) == 8
    assert np.all(np.diff(idx) >= 14) and np.all(np.diff(idx) <= 15)
    assert pick_keyframes(5, 8).tolist() == [0, 1, 2, 3, 4]
    assert pick_keyframes(10, 1).tolist() == [0]
    assert pick_keyframes(10, 2).tolist() == [0, 9]
    for n in range(1, 40):
        for k in range(1, n + 1):
            got = pick_keyframes(n, k)
            assert len(np.unique(got)) == k and got[0] == 0 and (k == 1 or got[-1] == n - 1)
    with pytest.raises(ValueError):
        pick_keyframes(0, 3)


def test_contact_sheet_layout_cells_labels_and_title(tmp_path):
    frames = list(moving_block(30))
    keys = pick_keyframes(len(frames), 6)
    chosen = [frames[i] for i in keys]
    path = contact_sheet(chosen, keys / 30.0, tmp_path / "sheet.png", cols=4,
                         title="a person walks to the sofa", labels=["start", "", "", "", "",
                                                                     "end"])
    sheet = iio.imread(path)
    layout = sheet_layout(6, (120, 160), 4, title=True)
    assert (layout.rows, layout.cols) == (2, 4)
    assert sheet.shape == (layout.height, layout.width, 3)
    assert layout.width == 4 * 160 + 5 * layout.gap
    assert layout.height == layout.title_h + 2 * (120 + layout.label_h) + 3 * layout.gap
    for i, frame in enumerate(chosen):
        x, y = layout.origin(i)
        np.testing.assert_array_equal(sheet[y:y + 120, x:x + 160], frame)  # pixel for pixel
        strip = sheet[y + 120:y + 120 + layout.label_h, x:x + 160]
        assert (strip.min(axis=2) < 100).sum() > 50  # caption text is drawn
    x, y = layout.origin(7)  # the unused cells stay white
    assert (sheet[y:y + 120, x:x + 160] == 255).all()
    assert (sheet[:layout.title_h].min(axis=2) < 100).sum() > 100  # the title


def test_contact_sheet_scale_no_captions_and_errors(tmp_path):
    frames = list(moving_block(3))
    sheet = iio.imread(contact_sheet(frames, None, tmp_path / "s.png", cols=5, scale=0.5))
    layout = sheet_layout(3, (120, 160), 5, labels=False, scale=0.5)
    assert layout.cols == 3 and layout.label_h == 0 and layout.title_h == 0
    assert sheet.shape == (layout.height, layout.width, 3) == (60 + 2 * layout.gap,
                                                               3 * 80 + 4 * layout.gap, 3)
    with pytest.raises(VideoError, match="2 times for 3 frames"):
        contact_sheet(frames, [0.0, 1.0], tmp_path / "t.png")
    with pytest.raises(VideoError, match="frame 1 is 80x60"):
        contact_sheet([frames[0], frames[0][:60, :80]], None, tmp_path / "t.png")
    with pytest.raises(VideoError, match=".png"):
        contact_sheet(frames, None, tmp_path / "t.jpg")
    assert listing(tmp_path) == ["s.png"]
