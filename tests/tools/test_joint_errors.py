"""tools/joint_errors.py: the per-group error is what was moved, windows are picked by their
caption words, and the table runs end to end on a synthesised clap with a shipped tokenizer."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))

import joint_errors as J  # noqa: E402

from hsi.synth.parametric_body import BodyShape  # noqa: E402
from hsi.synth.sequence import MotionSequence  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


def _windows(folder: Path) -> None:
    for k, (kind, text) in enumerate([("clap", "a person claps four times."),
                                      ("wave", "a person waves the right hand."),
                                      (None, "a person stands still.")]):
        rng = np.random.default_rng(k)
        seq = MotionSequence(BodyShape.sample(rng), rng).hold(0.5)
        if kind:
            seq.gesture(kind)
        seq.hold(0.5).motion(text).save(folder / f"w{k}.npz")


def test_group_errors_measure_the_moved_joints_only():
    rng = np.random.default_rng(0)
    ref = rng.normal(size=(10, 22, 3))
    rec = ref.copy()
    rec[:, [20, 21]] += np.array([0.0, 0.1, 0.0])   # the wrists 10 cm off
    e = J.group_errors(rec, ref)
    assert e["wrists"] == pytest.approx(100.0) and e["elbows"] == 0.0 and e["other"] == 0.0
    rec[:, 0] += 1.0  # a root offset moves every joint the same: root-aligned, it is nothing
    rec[:, 1:] += 1.0
    assert J.group_errors(rec, ref)["other"] == pytest.approx(0.0, abs=1e-9)


def test_windows_are_picked_by_caption_words(tmp_path):
    _windows(tmp_path)
    assert [p.name for p in J.pick(tmp_path, ["claps", "waves"], 10)] == ["w0.npz", "w1.npz"]
    assert [p.name for p in J.pick(tmp_path, [], 2)] == ["w0.npz", "w1.npz"]
    with pytest.raises(SystemExit, match="no window's caption holds any of"):
        J.pick(tmp_path, ["jumps"], 10)
    with pytest.raises(SystemExit, match="no .npz motion windows"):
        J.pick(tmp_path / "missing", [], 10)


def test_the_table_runs_on_a_shipped_tokenizer(tmp_path, capsys):
    _windows(tmp_path)
    ck = str(REPO / "checkpoints/msq-h3d263-everyday")
    assert J.main(["--checkpoint", ck, "--folder", str(tmp_path), "--words", "claps",
                   "--threads", "1"]) == 0
    row = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith(f"| {ck}")]
    cells = [c.strip() for c in row[0].strip("|").split("|")]
    assert cells[1] == "1" and all(float(c) >= 0.0 for c in cells[2:])
