"""The motion-task table (msq.eval.tasks): every section and column on tiny random bundles and
synthetic walks, finite figures, resume, clear config errors, and the Real row of the real
evaluator on real held-out windows. Random transformers check the plumbing, not quality."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from msq.config import ConfigError
from msq.motion import Motion
from msq.transformer_io import save_generator
from msq_hsi.paths import CHECKOUT
from tests.msq.tasks_helpers import tiny_generator
from tests.msq.test_tokenizer import walk

EVALUATOR = CHECKOUT / "checkpoints" / "msq-eval"   # shipped with the repository
CAPTIONS = ["a person walks forward slowly", "someone strolls while turning left",
            "a man marches quickly ahead", "the person walks in a wide curve",
            "a person takes brisk steps", "someone ambles forward", "a walker turns right",
            "a person paces forward at a steady speed"]


def _walk(i: int, fps: float = 30.0) -> np.ndarray:
    # 2.0-3.6 s: 40-72 frames at 20 fps; the last is 107 frames, cut to the tiny model's 96
    frames = 160 if i == 7 else 60 + 8 * i
    return walk(frames, fps=fps, speed=0.8 + 0.1 * i, stride_hz=0.8 + 0.05 * i,
                turn=0.4 * (i % 3 - 1))


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    torch.set_num_threads(1)
    root = tmp_path_factory.mktemp("tasks_eval")
    held, edits = root / "heldout", root / "edits"
    edits.mkdir()
    for i, cap in enumerate(CAPTIONS):
        Motion(_walk(i), 30.0, text=f"{cap}\na paraphrase {i}").save(held / f"w{i}.npz")
        np.savez(edits / f"triplet_{i}.npz", source_joints=_walk(i), target_joints=_walk(7 - i),
                 fps=np.float64(30.0), text=np.str_(f"walk differently {i}\nanother way"),
                 meta=np.str_("{}"))
    save_generator(root / "t2m", tiny_generator(length=True, seed=1))
    save_generator(root / "edit", tiny_generator(task="edit", seed=2))
    return root


def _overrides(root: Path, out: str, **extra) -> list[str]:
    base = dict(checkpoint=root / "t2m", edit_checkpoint=root / "edit", evaluator=EVALUATOR,
                heldout=root / "heldout", edits_heldout=root / "edits", repeats=3, runs=2,
                task_runs=1, mm_texts=2, mm_gens=2, steps=2, batch=4, out=root / out,
                progress="false", cfg_scale=1.0)
    base.update(extra)
    return [f"{k}={v}" for k, v in base.items()]


def _run(root: Path, out: str, **extra) -> dict:
    from msq.eval.tasks import run, tasks_config

    return run(tasks_config(_overrides(root, out, **extra)), command="test")


@pytest.fixture(scope="module")
def table(setup):
    return _run(setup, "table")


def test_every_section_and_column_with_finite_figures(setup, table):
    from msq.eval.tasks import load_heldout

    held = load_heldout(str(setup / "heldout"), max_frames=96)
    assert [len(j) for j in held.joints][-2:] == [72, 96]   # 30 -> 20 fps, the last one cut
    assert held.texts[0] == CAPTIONS[0]                     # the first caption is the text
    secs = table["sections"]
    assert list(secs) == ["t2m", "control", "inpaint", "edit"]
    t2m = secs["t2m"]["rows"]
    for key in ("top1", "top2", "top3", "fid", "mm_dist", "diversity", "multimodality",
                "foot_skating", "mpjpe_mm"):
        cell = t2m["ours"][key]
        assert math.isfinite(cell["mean"]) and math.isfinite(cell["ci"]), key  # 2 runs: a CI
    assert 0.0 <= t2m["ours"]["top1"]["mean"] <= t2m["ours"]["top3"]["mean"] <= 1.0
    assert all(math.isfinite(c["mean"]) for k, c in t2m["real"].items() if k != "mpjpe_mm")
    assert t2m["ours"]["mpjpe_mm"]["mean"] > 1.0  # random weights do not reproduce the walk
    assert math.isfinite(secs["t2m"]["length_mae_frames"])
    assert secs["control"]["n"] == 8 and secs["control"]["rows"]["ours"]["pelvis_error_cm"][
        "mean"] > 0
    assert set(secs["inpaint"]["rows"]) == {"prefix", "suffix", "inbetween", "upper", "lower"}
    for mode, row in secs["inpaint"]["rows"].items():
        assert math.isfinite(row["kept_error_mm"]["mean"]) and math.isfinite(row["fid"]["mean"])
        assert secs["inpaint"]["skipped"][mode] < 8, mode
    edit = secs["edit"]["rows"]
    assert edit["source"]["g2s_R@1"]["mean"] == 1.0   # the source retrieves itself
    assert edit["source"]["g2s_AvgR"]["mean"] == 1.0
    for row in edit.values():
        for k in ("g2t_R@1", "g2t_R@2", "g2t_R@3", "g2t_AvgR", "g2s_AvgR"):
            assert math.isfinite(row[k]["mean"]), k
        assert 1.0 <= row["g2t_AvgR"]["mean"] <= 8.0   # a batch of the 8 triplets
    md = (setup / "table.md").read_text()
    for head in ("## Text-to-motion", "## Trajectory control", "## Inpainting", "## Editing",
                 "Real (held-out)", "MSQ t2m (ours)", "MModality", "MPJPE to GT",
                 "Pelvis error (cm)", "Kept-part error (mm)", "| lower |", "g2t AvgR",
                 "g2s R@3", "Source as prediction", "Length estimator: mean absolute error"):
        assert head in md, head
    saved = json.loads((setup / "table.json").read_text())
    assert saved["machine"]["cores"] >= 1 and saved["checkpoints"]["checkpoint"]["bytes"] > 0
    assert all(s["wall_s"] >= 0 for s in saved["sections"].values())


def test_resume_reuses_a_finished_section_unless_forced_or_changed(setup, table):
    path = setup / "table.json"
    data = json.loads(path.read_text())
    data["sections"]["t2m"]["rows"]["ours"]["fid"]["mean"] = 123.0   # a mark only reuse keeps
    path.write_text(json.dumps(data))
    again = _run(setup, "table", sections="[t2m]")
    assert again["sections"]["t2m"]["reused"] is True
    assert again["sections"]["t2m"]["rows"]["ours"]["fid"]["mean"] == 123.0
    assert "123.000" in (setup / "table.md").read_text()
    assert list(again["sections"]) == ["t2m", "control", "inpaint", "edit"]  # others kept
    assert again["sections"]["control"] == dict(data["sections"]["control"], reused=True)
    changed = _run(setup, "table", sections="[t2m]", repeats=2)   # other settings: recomputed
    assert changed["sections"]["t2m"]["reused"] is False
    assert changed["sections"]["t2m"]["rows"]["ours"]["fid"]["mean"] != 123.0
    from msq.eval.tasks import section_settings
    from msq.eval.tasks_config import tasks_config

    cfg = tasks_config(_overrides(setup, "table"))
    before = section_settings(cfg, "t2m")
    weights = setup / "t2m" / "model.safetensors"
    os.utime(weights, (weights.stat().st_atime, weights.stat().st_mtime + 10))
    assert section_settings(cfg, "t2m") != before   # a retrained bundle is not reused
    path.write_text(json.dumps(data))
    forced = _run(setup, "table", sections="[t2m]", force="true")
    assert forced["sections"]["t2m"]["rows"]["ours"]["fid"]["mean"] != 123.0


def test_no_edit_checkpoint_says_not_run(setup):
    out = _run(setup, "noedit", sections="[edit]", edit_checkpoint="null")
    assert out["sections"]["edit"]["not_run"] == "no edit checkpoint"
    assert "not run (no edit checkpoint)" in (setup / "noedit.md").read_text()


def test_bad_config_errors_clearly(setup, tmp_path, capsys):
    from msq.cli import main
    from msq.eval.tasks_config import check_config, tasks_config

    with pytest.raises(ConfigError, match=r"checkpoint=.*nope: not found; expected a generator"):
        check_config(tasks_config(_overrides(setup, "x", checkpoint=tmp_path / "nope")))
    with pytest.raises(ConfigError, match="edit_checkpoint=null to skip"):
        check_config(tasks_config(_overrides(setup, "x", edit_checkpoint=tmp_path / "none")))
    with pytest.raises(ConfigError, match=r"sections=\['t2m', 'dance'\]"):
        check_config(tasks_config(_overrides(setup, "x", sections="[t2m,dance]")))
    with pytest.raises(ConfigError, match="runs=0: expected at least 1"):
        check_config(tasks_config(_overrides(setup, "x", runs=0)))
    with pytest.raises(ConfigError, match="t2m_foot_fit_iters=-1: expected a whole number"):
        check_config(tasks_config(_overrides(setup, "x", t2m_foot_fit_iters=-1)))
    with pytest.raises(ConfigError, match="control_foot_fit_iters=1.5: expected a value of type"):
        check_config(tasks_config(_overrides(setup, "x", control_foot_fit_iters=1.5)))
    rc = main(["evaluate-tasks", f"checkpoint={tmp_path / 'nope'}", f"out={tmp_path / 'o'}"])
    assert rc == 1 and "checkpoint=" in capsys.readouterr().err
    assert not (tmp_path / "o.json").exists() and not (tmp_path / "o.md").exists()


@pytest.fixture(scope="module")
def heldout_windows(tmp_path_factory) -> Path:
    """A small held-out caption corpus, built the way the shipped table's is (held-out seeds)."""
    import sys

    sys.path.insert(0, str(CHECKOUT / "tools"))
    import make_caption_corpus

    out = tmp_path_factory.mktemp("heldout")
    assert make_caption_corpus.main(["--out", str(out), "--seeds", "100000:100022",
                                     "--quiet"]) == 0
    return out


def test_real_row_beats_chance_on_real_heldout_windows(heldout_windows):
    from msq.eval import Evaluator
    from msq.eval.tasks import load_heldout, real_row

    held = load_heldout(str(heldout_windows), limit=64)
    assert len(held.texts) == 64 and all(len(f) <= 196 for f in held.feats)
    row = real_row(Evaluator.from_pretrained(EVALUATOR), held, repeats=5, seed=0)
    # chance is 1/32 in batches of 32; the shipped evaluator measured 0.775 / 0.950 here
    assert row["top1"]["mean"] > 0.5 and row["top3"]["mean"] > 0.8
    assert row["top1"]["mean"] <= row["top2"]["mean"] <= row["top3"]["mean"]
    assert math.isfinite(row["fid"]["mean"]) and row["fid"]["ci"] is None
