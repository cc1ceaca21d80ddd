"""tools/scale_presets_a4.py: every preset trained with one budget, resume / skip, the refusal
of a folder trained with another budget, and the table's figures."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))

import scale_presets_a4 as A4  # noqa: E402

from msq.motion import Motion  # noqa: E402


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    """Four small random-walk motions at 30 fps (train and held-out alike)."""
    root = tmp_path_factory.mktemp("corpus")
    rng = np.random.default_rng(0)
    for i in range(4):
        j = np.cumsum(rng.normal(scale=0.01, size=(70, 22, 3)), 0) + np.array([0, 0, 1.0])
        Motion(j.astype(np.float32), 30.0).save(root / f"seed_{i:06d}.npz")
    return root


def _args(corpus: Path, out: Path, *extra: str) -> list[str]:
    return ["--presets", "2", "4", "--out-root", str(out), "--data", str(corpus), "--heldout",
            str(corpus), "--representation", "joints66", "--steps", "3", "--warmup", "1",
            "--batch-size", "4", "--no-cmu", "--eval-every", "0", "--window", "64",
            "--out-md", str(out / "a4.md"), "--out-json", str(out / "a4.json"),
            "--override", "tokenizer.width=16", "tokenizer.depth=1", "window=32", *extra]


def test_presets_share_the_budget_and_resume_skips(corpus: Path, tmp_path: Path,
                                                   capsys) -> None:
    assert A4.main(_args(corpus, tmp_path)) == 0
    rows = json.loads((tmp_path / "a4.json").read_text())
    assert [r["scales"] for r in rows] == [2, 4]
    # 64 frames = 16 latent steps: ref counts x 16 / 49, rounded (16 -> 5, 24 -> 8, 32 -> 10)
    assert [r["tokens"] for r in rows] == [5 + 16, 5 + 8 + 10 + 16]
    for preset in ("2", "4"):
        cfg = json.loads((tmp_path / f"scales{preset}/ckpt/state.json").read_text())
        assert cfg["step"] == 3 and cfg["config"]["tokenizer"]["scales"] == preset
        assert {k: cfg["config"][k] for k in ("steps", "lr", "batch_size", "seed")} == {
            "steps": 3, "lr": 1e-3, "batch_size": 4, "seed": 0}
    md = (tmp_path / "a4.md").read_text()
    assert md.count("\n| 2 |") == 1 and md.count("\n| 4 |") == 1 and "budget" in md
    capsys.readouterr()
    # a second run trains nothing and reports the same figures
    assert A4.main(_args(corpus, tmp_path)) == 0
    assert capsys.readouterr().out.count("already at step 3") == 2
    assert json.loads((tmp_path / "a4.json").read_text()) == [
        {**r, "train_s": pytest.approx(r["train_s"])} for r in rows]


def test_a_folder_with_another_budget_is_refused(corpus: Path, tmp_path: Path,
                                                 capsys) -> None:
    assert A4.main(_args(corpus, tmp_path, "--presets", "2")) == 0
    assert A4.main(_args(corpus, tmp_path, "--presets", "2", "--lr", "5e-4")) == 2
    err = capsys.readouterr().err
    assert "scales2: trained with another budget" in err and "'lr': (0.001, 0.0005)" in err


def test_bad_schedule_is_refused() -> None:
    with pytest.raises(SystemExit):
        A4.parse_args(["--steps", "10", "--warmup", "10"])
