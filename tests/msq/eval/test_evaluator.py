"""The evaluator (msq.eval): trains on a tiny captioned set and retrieves better than chance,
resumes exactly, round-trips through its folder, and names bad input."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from msq.axes import yup_to_zup
from msq.checkpoint import CheckpointError
from msq.eval import Evaluator
from msq.eval.evaluator import pad_features
from msq.eval.train_evaluator import train, train_config
from msq.motion import Motion
from msq.skeleton import CANONICAL_BONE_LENGTHS, PARENTS, RAW_OFFSETS

CLASSES = {
    "a person walks forward": "walk",
    "a person jumps up and down on the spot": "jump",
    "a person stands still": "stand",
    "a person crouches down low": "crouch",
}


def _rest_pose() -> np.ndarray:
    """The canonical body's rest pose, z-up, feet on the floor: (22, 3)."""
    pos = np.zeros((22, 3))
    for j in range(1, 22):
        pos[j] = pos[PARENTS[j]] + RAW_OFFSETS[j] * CANONICAL_BONE_LENGTHS[j]
    pos = yup_to_zup(pos)
    return pos - [0.0, 0.0, pos[:, 2].min()]


def _motion(kind: str, rng: np.random.Generator, frames: int = 50) -> np.ndarray:
    t = np.arange(frames)[:, None] / 20.0
    j = np.repeat(_rest_pose()[None], frames, 0) + rng.normal(scale=0.003, size=(frames, 22, 3))
    if kind == "walk":
        j[:, :, 1] += rng.uniform(0.8, 1.4) * t
    elif kind == "jump":
        j[:, :, 2] += 0.25 * np.abs(np.sin(np.pi * rng.uniform(1.5, 2.5) * t))
    elif kind == "crouch":
        j[:, [0, 3, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21], 2] -= 0.35 * np.minimum(t, 1)
    return j.astype(np.float32)


@pytest.fixture(scope="module")
def captioned(tmp_path_factory):
    root = tmp_path_factory.mktemp("captions")
    rng = np.random.default_rng(0)
    for i in range(40):
        text = list(CLASSES)[i % 4]
        Motion(_motion(CLASSES[text], rng), 20.0, text=f"{text}\nsomeone: {text[9:]}").save(
            root / f"m{i:03d}.npz")
    return root


def _args(data, out, steps: int, *extra: str) -> list[str]:
    return [f"data={data}", f"heldout={data}", f"out={out}", f"steps={steps}", "batch_size=16",
            "warmup=5", "lr=2e-3", "log_every=5", "eval_every=20", "eval_repeats=2",
            "save_every=1000", "threads=1", "model.width=32", "model.blocks=2",
            "model.text_hidden=64", "model.embed_dim=32", "model.dropout=0.1", *extra]


@pytest.fixture(scope="module")
def trained(captioned, tmp_path_factory):
    out = tmp_path_factory.mktemp("ev")
    train(train_config(_args(captioned, out, 40)))
    assert "val_top1" in (out / "metrics.csv").read_text().splitlines()[0]
    return out


def _real_set(folder) -> tuple[np.ndarray, np.ndarray, list[str]]:
    from msq.train.data import encode_motions, load_motion_folder

    motions = load_motion_folder(folder)
    clips = encode_motions(motions, "h3d263", 20.0, "test")
    feats, lengths = pad_features([c.features for c in clips])
    return feats, lengths, [m.text.split("\n")[0] for m in motions]


def test_trained_evaluator_retrieves_better_than_chance(trained, captioned) -> None:
    ev = Evaluator.from_pretrained(trained)
    feats, lengths, texts = _real_set(captioned)
    m = ev.embed_motion(feats, lengths)
    t = ev.embed_text(list(CLASSES))
    assert m.shape == (40, 32) and np.allclose(np.linalg.norm(m, axis=1), 1.0, atol=1e-5)
    # classify every motion by its nearest class caption: chance is 1/4
    predicted = [list(CLASSES)[k] for k in np.argmax(m @ t.T, axis=1)]
    accuracy = np.mean([p == q for p, q in zip(predicted, texts, strict=True)])
    assert accuracy >= 0.75, accuracy
    csv = (trained / "metrics.csv").read_text().splitlines()
    assert csv[0].startswith("step,lr,loss") and len(csv) == 1 + 40 // 5
    col = {name: i for i, name in enumerate(csv[0].split(","))}
    loss = [float(r.split(",")[col["loss"]]) for r in csv[1:]]
    assert loss[-1] < loss[0]
    assert float(csv[-1].split(",")[col["val_top1"]]) >= 0.6  # held-out (here: the same set)
    row = ev.score_set(feats, lengths, texts, real_feats=feats, real_lengths=lengths,
                       mm_feats=feats[:8].reshape(2, 4, *feats.shape[1:]),
                       mm_lengths=lengths[:8].reshape(2, 4), repeats=3, batch_size=8)
    assert row["n"] == 40 and row["fid"] == pytest.approx(0.0, abs=1e-6)
    # 4 captions, each repeated: the twins do not compete, so chance top-1 is 1/4
    assert row["top2"] <= row["top3"] <= 1.0 and row["top1"] >= 0.6
    assert row["diversity"] > 0 and row["multimodality"] > 0 and row["top1_ci"] >= 0
    assert 0.0 <= row["foot_skating"] < 0.5


def test_normalisation_stats_in_config(trained, captioned) -> None:
    import json

    from msq.train.data import encode_motions, load_motion_folder

    cfg = json.loads((trained / "config.json").read_text())["config"]
    clips = encode_motions(load_motion_folder(captioned), "h3d263", 20.0, "test")
    allf = np.concatenate([c.features for c in clips]).astype(np.float64)
    assert len(cfg["mean"]) == 263
    np.testing.assert_allclose(cfg["mean"], allf.mean(0), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(cfg["std"], allf.std(0), rtol=1e-5, atol=1e-6)


def test_resume_is_exact(captioned, tmp_path) -> None:
    straight, split = tmp_path / "a", tmp_path / "b"
    train(train_config(_args(captioned, straight, 12, "eval_every=0")))
    train(train_config(_args(captioned, split, 6, "eval_every=0")))
    # the same schedule (steps=12) continued from the step-6 checkpoint
    train(train_config(_args(captioned, split, 12, "eval_every=0")))
    a = load_file(str(straight / "model.safetensors"))
    b = load_file(str(split / "model.safetensors"))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_save_load_round_trip_is_exact(trained, tmp_path) -> None:
    ev = Evaluator.from_pretrained(trained)
    ev.save_pretrained(tmp_path / "copy")
    again = Evaluator.from_pretrained(tmp_path / "copy")
    feats = np.random.default_rng(0).normal(size=(3, 30, 263)).astype(np.float32)
    lengths = np.array([30, 12, 5])
    assert np.array_equal(ev.embed_motion(feats, lengths), again.embed_motion(feats, lengths))
    assert np.array_equal(ev.embed_text(["a person walks"]), again.embed_text(["a person walks"]))
    # padding beyond a motion's length must not change its embedding
    longer = np.concatenate([feats, 100 * np.ones((3, 10, 263), np.float32)], axis=1)
    np.testing.assert_allclose(ev.embed_motion(longer, lengths), ev.embed_motion(feats, lengths),
                               atol=1e-6)


def test_bad_input_is_named(trained, tmp_path) -> None:
    ev = Evaluator.from_pretrained(trained)
    with pytest.raises(ValueError, match=r"\(B, T, 263\)"):
        ev.embed_motion(np.zeros((2, 10, 262), np.float32), [10, 10])
    with pytest.raises(ValueError, match="one length per motion"):
        ev.embed_motion(np.zeros((2, 10, 263), np.float32), [10])
    with pytest.raises(ValueError, match=r"lengths must lie in \[1, 10\]"):
        ev.embed_motion(np.zeros((2, 10, 263), np.float32), [10, 11])
    with pytest.raises(ValueError, match="one text per motion"):
        ev.score_set(np.zeros((2, 10, 263), np.float32), np.array([10, 10]), ["walk"])
    with pytest.raises(FileNotFoundError, match="config.json"):
        Evaluator.from_pretrained(tmp_path)
    (tmp_path / "config.json").write_text('{"format": "msq-tokenizer"}')
    (tmp_path / "model.safetensors").write_bytes(b"")
    with pytest.raises(CheckpointError, match="msq-eval"):
        Evaluator.from_pretrained(tmp_path)


def test_config_and_data_errors(tmp_path) -> None:
    from msq.config import ConfigError

    with pytest.raises(ConfigError, match="no_such_key"):
        train_config(["no_such_key=1"])
    bare = tmp_path / "bare"
    Motion(_motion("stand", np.random.default_rng(0)), 20.0).save(bare / "m.npz")
    with pytest.raises(ValueError, match="no motion has a caption"):
        train(train_config(_args(bare, tmp_path / "out", 2, "heldout=null")))
