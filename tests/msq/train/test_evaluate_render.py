"""`msq reconstruct ... render=SIDE.mp4`: the side-by-side video of input and reconstruction."""

from __future__ import annotations

from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from msq.motion import Motion
from msq.render_compare import HEADER_FRACTION
from msq.tokenizer import MSQTokenizer
from msq.train.evaluate import reconstruct


@pytest.fixture(scope="module")
def setup(tmp_path_factory) -> tuple[Path, Path]:
    """An untrained tiny joints66 tokenizer (its reconstruction is far from the input) and a
    0.4 s random-walk motion at its 30 fps."""
    root = tmp_path_factory.mktemp("rec")
    model = MSQTokenizer(representation="joints66", width=16, depth=1, latent_dim=8, scales="2")
    model.save_pretrained(root / "tok")
    rng = np.random.default_rng(0)
    joints = np.cumsum(rng.normal(scale=0.01, size=(12, 22, 3)), 0) + np.array([0, 0, 1.0])
    Motion(joints.astype(np.float32), 30.0).save(root / "walk.npz")
    return root / "tok", root / "walk.npz"


def test_render_writes_every_frame_with_differing_halves(setup, tmp_path: Path,
                                                         capsys) -> None:
    tok, src = setup
    side = tmp_path / "side.mp4"
    reconstruct([f"checkpoint={tok}", f"input={src}", f"out={tmp_path / 'rec.npz'}",
                 f"render={side}"])
    assert "side-by-side video (12 frames)" in capsys.readouterr().out
    video = iio.imread(side)
    assert video.shape[0] == len(Motion.load(src).joints) == 12
    assert video.shape[1:] == (560, 960, 3)
    top = int(np.ceil(video.shape[1] * HEADER_FRACTION))
    frame = video[6].astype(np.int16)
    left, right = frame[top:, :480], frame[top:, 480:]
    assert (np.abs(left - right).max(-1) > 60).sum() > 50  # the untrained reconstruction shows
    # the header's frame counter moves on from frame to frame
    assert np.abs(video[0, :top].astype(np.int16) - video[10, :top]).max() > 60
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.npz", "side.mp4"]


def test_render_needs_an_mp4_name(setup, tmp_path: Path) -> None:
    tok, src = setup
    with pytest.raises(ValueError, match=r"render=.*side\.gif: expected a file name ending "
                                         r"in \.mp4 \(got '\.gif'\)"):
        reconstruct([f"checkpoint={tok}", f"input={src}", f"out={tmp_path / 'rec.npz'}",
                     f"render={tmp_path / 'side.gif'}"])
    assert not list(tmp_path.iterdir())  # refused before the reconstruction was written
