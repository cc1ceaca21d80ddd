"""The masked-transformer trainer: loss falls, exact resume, outputs and bundle, CLI, DDP."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from msq.train.train_transformer import train, train_config
from msq.transformer_io import load_generator
from tests.msq.train.test_tokens import TOKENIZER, walking_body, write_t2m_folder

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    return write_t2m_folder(tmp_path_factory.mktemp("t2m") / "data")


def _args(data: Path, out: Path, steps: int, *extra: str) -> list[str]:
    return [f"data={data}", "heldout=null", f"tokenizer={TOKENIZER}", f"out={out}",
            f"steps={steps}", "transformer.width=32", "transformer.depth=1",
            "transformer.heads=2", "length.hidden=32", "batch_size=2", "warmup=2",
            "log_every=1", "save_every=100", "progress=false", "threads=1", *extra]


def _csv(path: Path) -> list[dict[str, str]]:
    rows = [r.split(",") for r in path.read_text().splitlines()]
    return [dict(zip(rows[0], r, strict=True)) for r in rows[1:]]


def test_loss_falls_on_a_repeated_batch(data: Path, tmp_path: Path) -> None:
    # 7 pairs in one batch of 7: every step sees the same samples
    train(train_config(_args(data, tmp_path, 40, "batch_size=7", "lr=3e-3", "min_lr=3e-3",
                             "transformer.dropout=0", "transformer.cond_drop=0",
                             "length.dropout=0", "length_weight=1", "weight_decay=0")))
    rows = _csv(tmp_path / "metrics.csv")
    tok = [float(r["token_loss"]) for r in rows]
    ln = [float(r["length_loss"]) for r in rows]
    assert len(rows) == 40
    assert np.mean(tok[:3]) > 6.5  # ~ln(1000) at the start
    assert np.mean(tok[-5:]) < 0.6 * np.mean(tok[:3])
    assert np.mean(ln[-5:]) < 0.5 * np.mean(ln[:3])


def test_resume_is_bit_identical(data: Path, tmp_path: Path) -> None:
    # 7 pairs / 2 = 3 batches per epoch: 8 steps cross two epoch boundaries
    train(train_config(_args(data, tmp_path / "a", 8)))
    train(train_config(_args(data, tmp_path / "b", 8, "stop_at=4")))
    assert json.loads((tmp_path / "b/ckpt/state.json").read_text())["step"] == 4
    stamps = {p: p.stat().st_mtime_ns for p in (tmp_path / "b/cache").iterdir()}
    train(train_config(_args(data, tmp_path / "b", 8)))
    for name in ("ckpt/model.safetensors", "ckpt/optimizer.safetensors",
                 "final/model.safetensors", "final/length.safetensors"):
        a, b = load_file(str(tmp_path / "a" / name)), load_file(str(tmp_path / "b" / name))
        assert a and a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name
    # the resumed run read the token and text caches of its first part, writing nothing
    assert len(stamps) == 2
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "b/cache").iterdir()} == stamps
    a_rows, b_rows = _csv(tmp_path / "a/metrics.csv"), _csv(tmp_path / "b/metrics.csv")
    assert [r["loss"] for r in a_rows] == [r["loss"] for r in b_rows]


def test_outputs_bundle_and_heldout(data: Path, tmp_path: Path) -> None:
    final = train(train_config(_args(data, tmp_path, 4, f"heldout={data}", "eval_every=2")))
    rows = _csv(tmp_path / "metrics.csv")
    assert [r["step"] for r in rows] == ["1", "2", "3", "4"]
    assert rows[0]["val_acc"] == "" and 0 <= float(rows[1]["val_acc"]) <= 1
    assert float(rows[3]["val_loss"]) > 0 and float(rows[3]["val_len_acc"]) >= 0
    assert (tmp_path / "curves.png").stat().st_size > 1000
    gen = load_generator(final)
    assert gen.meta["task"] == "t2m" and gen.meta["fps"] == 20.0
    assert gen.meta["training"]["step"] == 4 and "val_acc" in gen.meta["training"]
    assert gen.transformer.config.width == 32 and not gen.transformer.training
    assert gen.length is not None and gen.length.config.max_steps == 49
    ckpt = load_file(str(tmp_path / "ckpt/model.safetensors"))
    sd = gen.transformer.state_dict()
    assert all(torch.equal(ckpt[f"transformer.{k}"], v) for k, v in sd.items())


def test_edit_task_trains_with_source(tmp_path: Path) -> None:
    folder = tmp_path / "edit"
    folder.mkdir()
    for i in range(4):
        np.savez(folder / f"e{i}.npz", source_joints=walking_body(50 + 10 * i, 20.0, 0.5),
                 target_joints=walking_body(60, 20.0, 1.5), fps=np.float64(20.0),
                 text=np.str_("walk faster"), meta=np.str_("{}"))
    final = train(train_config(_args(folder, tmp_path / "o", 2, "task=edit")))
    gen = load_generator(final)
    assert gen.meta["task"] == "edit" and gen.transformer.config.source_motion


def test_cli_verb(data: Path, tmp_path: Path, capsys) -> None:
    from msq.cli import main

    assert main(["train-transformer", *_args(data, tmp_path, 2)]) == 0
    assert "generator written to" in capsys.readouterr().out
    assert main(["train-transformer", *_args(data, tmp_path / "x", 2, "task=nope")]) == 1
    assert "task='nope': expected one of ['t2m', 'edit']" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()  # refused before the tokenizer was loaded


def test_ddp_two_cpu_ranks_stay_identical(data: Path, tmp_path: Path) -> None:
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(REPO))
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           "-m", "msq.train.train_transformer", *_args(data, tmp_path, 3, "batch_size=1")]
    res = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-3000:]
    sums = json.loads((tmp_path / "replicas.json").read_text())
    assert len(sums) == 2 and sums[0] == sums[1]
    assert "2 process(es)" in res.stdout
    assert json.loads((tmp_path / "ckpt/state.json").read_text())["step"] == 3


def test_init_starts_from_a_bundle_and_refuses_another_architecture(data: Path,
                                                                    tmp_path: Path) -> None:
    from msq.checkpoint import CheckpointError

    base = train(train_config(_args(data, tmp_path / "base", 3)))
    # an Adam step moves a weight by about lr: with lr 1e-9 the fine-tune stays where init put it
    tiny = ("lr=1e-9", "min_lr=1e-9", "weight_decay=0")
    tuned = train(train_config(_args(data, tmp_path / "tuned", 1, f"init={base}", *tiny)))
    fresh = train(train_config(_args(data, tmp_path / "fresh", 1, "seed=5", *tiny)))
    a, b, c = (load_generator(p) for p in (base, tuned, fresh))
    sa, sb, sc = (g.transformer.state_dict() for g in (a, b, c))
    assert all(torch.allclose(sa[k], sb[k], atol=1e-7) for k in sa)
    assert max((sa[k] - sc[k]).abs().max().item() for k in sa) > 0.01
    la, lb = a.length.state_dict(), b.length.state_dict()
    assert all(torch.allclose(la[k], lb[k], atol=1e-7) for k in la)
    with pytest.raises(CheckpointError, match=r"its transformer differs .* width \(32 vs 48\)"):
        train(train_config(_args(data, tmp_path / "wide", 1, f"init={base}",
                                 "transformer.width=48")))
