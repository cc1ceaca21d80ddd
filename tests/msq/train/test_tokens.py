"""Token datasets: captions split into pairs, crops, the tokenizer cache, text embeddings, edit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from msq.axes import yup_to_zup
from msq.motion import Motion
from msq.skeleton import NUM_JOINTS, PARENTS, canonical_offsets
from msq.tokenizer import MSQTokenizer
from msq.train.tokens import build_pairs, crop_starts, split_captions

REPO = Path(__file__).resolve().parents[3]
TOKENIZER = REPO / "checkpoints/msq-h3d263"


def walking_body(frames: int, fps: float, speed: float, sway: float = 0.05) -> np.ndarray:
    """The canonical rest pose gliding forward at `speed` m/s and swaying sideways: (T, 22, 3)
    z-up metres, feet on the floor."""
    rest = np.zeros((NUM_JOINTS, 3))
    for j in range(1, NUM_JOINTS):
        rest[j] = rest[PARENTS[j]] + canonical_offsets()[j]
    t = np.arange(frames) / fps
    joints = np.repeat(rest[None], frames, 0)
    joints[..., 0] += sway * np.sin(2 * np.pi * t)[:, None]
    joints[..., 2] += speed * t[:, None]
    zup = yup_to_zup(joints)
    zup[..., 2] -= zup[..., 2].min()
    return zup.astype(np.float32)


def write_t2m_folder(root: Path) -> Path:
    """Three captioned motions at 30 fps: 2 s, 3 s and 12 s (the last needs cropping)."""
    root.mkdir(parents=True, exist_ok=True)
    specs = [(60, 0.5, "a person walks slowly\nsomeone strolls forward"),
             (90, 1.5, "a person runs forward"),
             (360, 1.0, "a person walks a long way\n\n  walking for a while  \n")]
    for i, (frames, speed, text) in enumerate(specs):
        Motion(walking_body(frames, 30.0, speed), 30.0, text=text).save(root / f"m{i}.npz")
    return root


@pytest.fixture(scope="module")
def tokenizer() -> MSQTokenizer:
    return MSQTokenizer.from_pretrained(TOKENIZER)


def test_captions_and_crops() -> None:
    assert split_captions("a b\n\n  c  \n") == ["a b", "c"]
    assert crop_starts(100, 196, 98) == [0]
    assert crop_starts(300, 196, 98) == [0, 98, 104]
    assert crop_starts(294, 196, 98) == [0, 98]


def test_t2m_pairs_tokens_and_cache(tokenizer: MSQTokenizer, tmp_path: Path) -> None:
    folder = write_t2m_folder(tmp_path / "data")
    cache = tmp_path / "cache"
    data = build_pairs(folder, tokenizer, "t2m", cache, max_frames=196, crop_stride=98)
    # 12 s at 20 fps = 240 frames -> 239 h3d263 frames -> crops at 0 and 43
    assert data.num_clips == 4
    assert data.frames.tolist() == [39, 59, 196, 196]
    assert len(data) == 2 + 1 + 2 + 2  # each caption of each clip is a pair
    # the ids are the tokenizer's own encoding of the resampled first motion
    m = Motion.load(folder / "m0.npz").resample(20.0)
    want = tokenizer.encode(tokenizer.representation.encode(m.joints))
    for s, w in enumerate(want):
        got = data.ids[s][0]
        assert np.array_equal(got[got >= 0], w.numpy())
    counts = tokenizer.preset.token_counts(196)
    assert [int((t[2] >= 0).sum()) for t in data.ids] == counts
    b = data.batch([0, 6])
    assert b.cond.text.shape == (2, 384) and b.cond.words.shape[0] == 2
    assert b.cond.words_mask.sum(1).min() >= 3  # [CLS] + words + [SEP]
    assert [t.shape[1] for t in b.ids] == counts  # trimmed to the longest in the batch
    assert b.frames.tolist() == [39, 196]
    # same captions give the same sentence embedding, different ones differ
    s = data.bank.sentence
    assert s.shape == (5, 384) and not np.allclose(s[0], s[1])
    files = sorted(p.name for p in cache.iterdir())
    assert len(files) == 2 and files[0].startswith("text-") and files[1].startswith("tokens-")
    # a second build reads the caches: identical arrays, no re-encoding (cache files unchanged)
    stamps = {p: p.stat().st_mtime_ns for p in cache.iterdir()}
    again = build_pairs(folder, tokenizer, "t2m", cache, max_frames=196, crop_stride=98)
    assert {p: p.stat().st_mtime_ns for p in cache.iterdir()} == stamps
    assert all(np.array_equal(a, b) for a, b in zip(data.ids, again.ids, strict=True))
    assert np.array_equal(data.bank.sentence, again.bank.sentence)
    # sentence-only mode: no word tokens in the batches
    plain = build_pairs(folder, tokenizer, "t2m", cache, words=False)
    assert plain.batch([0]).cond.words is None


def test_empty_caption_is_an_error(tokenizer: MSQTokenizer, tmp_path: Path) -> None:
    Motion(walking_body(40, 20.0, 1.0), 20.0, text=" \n ").save(tmp_path / "x.npz")
    with pytest.raises(ValueError, match=r"x\.npz: empty text"):
        build_pairs(tmp_path, tokenizer, "t2m", tmp_path / "cache")


def test_edit_triplets(tokenizer: MSQTokenizer, tmp_path: Path) -> None:
    folder = tmp_path / "edit"
    folder.mkdir()
    for i in range(2):
        np.savez(folder / f"e{i}.npz", source_joints=walking_body(50, 20.0, 0.5),
                 target_joints=walking_body(61 + 20 * i, 20.0, 1.5), fps=np.float64(20.0),
                 text=np.str_("walk faster\nspeed up"), meta=np.str_("{}"))
    data = build_pairs(folder, tokenizer, "edit", tmp_path / "cache", words=False)
    assert len(data) == 4 and data.frames.tolist() == [60, 80]
    b = data.batch([0, 3])
    assert b.cond.source is not None
    assert [int((t[0] >= 0).sum()) for t in b.cond.source] == tokenizer.preset.token_counts(49)
    assert [int((t[1] >= 0).sum()) for t in b.ids] == tokenizer.preset.token_counts(80)
    assert not torch.equal(b.ids[-1][0, :10], b.cond.source[-1][0, :10])
    np.savez(folder / "bad.npz", source_joints=walking_body(50, 20.0, 0.5), fps=20.0,
             text=np.str_("x"))
    with pytest.raises(ValueError, match=r"bad\.npz.*missing \['target_joints'\]"):
        build_pairs(folder, tokenizer, "edit", tmp_path / "cache2")
