"""msq.train.loop on a tiny model: refused settings, final/ only for a finished run, Ctrl-C,
exact resume (also with evaluation and exports drawing random numbers), clear resume errors,
the CSV after a crash, atomic checkpoint folders; and a real Ctrl-C of `msq train-tokenizer`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file
from torch import nn

from msq.checkpoint import CheckpointError
from msq.motion import Motion
from msq.train import loop as L
from msq.train import resume as R

REPO = Path(__file__).resolve().parents[3]


@dataclass
class Cfg:
    out: str
    steps: int = 9
    batch_size: int = 4
    lr: float = 1e-2
    min_lr: float = 1e-3
    warmup: int = 2
    grad_clip: float = 1.0
    log_every: int = 1
    eval_every: int = 0
    save_every: int = 100
    max_minutes: float = 0.0
    stop_at: int = 0
    resume: bool = True
    progress: bool = False


DATA = torch.randn(24, 3, generator=torch.Generator().manual_seed(0))


def _run(cfg: Cfg, width: int = 8, on_loss=None, evaluate=None, export_draws: bool = False
         ) -> tuple[nn.Module, L.LoopResult]:
    """A small regression net with dropout (so the RNG matters) over a fixed data set."""
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(3, width), nn.Dropout(0.2), nn.Linear(width, 1))
    opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, foreach=False)
    bs = cfg.batch_size

    def batches(epoch, skip, rank, world):
        order = torch.randperm(len(DATA), generator=torch.Generator().manual_seed(epoch))
        for b in range(skip, len(DATA) // bs):
            yield DATA[order[b * bs:(b + 1) * bs]]

    def loss(x):
        if on_loss is not None:
            on_loss()
        return {"loss": ((net(x)[:, 0] - x.sum(1)) ** 2).mean()}

    def export(folder: Path, progress: L.Progress) -> None:
        if export_draws:
            torch.rand(3)  # an export that draws (a model built for it) must not change training
        (folder / "config.json").write_text(json.dumps({"step": progress.step,
                                                        "complete": progress.complete}))

    hooks = L.LoopHooks(batches=batches, per_epoch=L.batches_per_epoch(len(DATA), bs),
                        loss=loss, export=export, evaluate=evaluate,
                        val_columns=("val_x",) if evaluate else ())
    return net, L.run_loop(cfg, "tiny", net, opt, hooks)


def _weights(out: Path) -> dict[str, torch.Tensor]:
    return load_file(str(out / "ckpt" / "model.safetensors"))


def _same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.parametrize("field,value", [("steps", 0), ("steps", -3), ("batch_size", 0),
                                         ("log_every", 0), ("save_every", 0), ("lr", 0.0)])
def test_settings_a_run_cannot_use_are_refused(tmp_path: Path, field: str, value) -> None:
    cfg = Cfg(str(tmp_path), **{field: value})
    with pytest.raises(ValueError, match=rf"{field}={value}: expected"):
        _run(cfg)
    assert not (tmp_path / "final").exists() and not (tmp_path / "ckpt").exists()


def test_no_full_batch_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="7 windows give no batch of 8 per process x 1"):
        L.batches_per_epoch(7, 8, 1, "windows")
    with pytest.raises(ValueError, match="batch_size=0"):
        L.batches_per_epoch(7, 0)


def test_final_only_for_a_finished_run(tmp_path: Path, capsys) -> None:
    _, res = _run(Cfg(str(tmp_path), stop_at=4))
    assert not res.complete and res.stopped_by == "stop_at" and res.export == tmp_path / "latest"
    assert not (tmp_path / "final").exists()
    assert json.loads((tmp_path / "latest/config.json").read_text()) == {"step": 4,
                                                                         "complete": False}
    assert "stopped at step 4 of 9 (stop_at)" in capsys.readouterr().out
    _, res = _run(Cfg(str(tmp_path)))
    assert res.complete and res.export == tmp_path / "final" and res.step == 9
    assert json.loads((tmp_path / "final/config.json").read_text())["complete"] is True
    assert not (tmp_path / "latest").exists()
    # running the finished command again trains nothing
    _, res = _run(Cfg(str(tmp_path)))
    assert res.complete and "already at step 9 of 9" in capsys.readouterr().out


def test_budget_stop_writes_latest(tmp_path: Path) -> None:
    _, res = _run(Cfg(str(tmp_path), max_minutes=1e-9))
    assert res.step == 1 and res.stopped_by == "max_minutes"
    assert (tmp_path / "latest/config.json").is_file() and not (tmp_path / "final").exists()


def test_ctrl_c_saves_and_resume_is_exact(tmp_path: Path, capsys) -> None:
    _run(Cfg(str(tmp_path / "straight")))
    calls = []
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN when pytest runs as a background job

    def ctrl_c_in_step_5() -> None:
        calls.append(1)
        if len(calls) == 5:
            os.kill(os.getpid(), signal.SIGINT)  # arrives mid-step: the step still completes

    with pytest.raises(L.TrainingInterrupted) as err:
        _run(Cfg(str(tmp_path / "split")), on_loss=ctrl_c_in_step_5)
    assert err.value.code == 130
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        "interrupted at step 5; resume with the same command")
    assert json.loads((tmp_path / "split/ckpt/state.json").read_text())["step"] == 5
    assert (tmp_path / "split/latest").is_dir() and not (tmp_path / "split/final").exists()
    assert signal.getsignal(signal.SIGINT) is before  # handler restored
    _run(Cfg(str(tmp_path / "split")))
    assert _same(_weights(tmp_path / "straight"), _weights(tmp_path / "split"))
    a = (tmp_path / "straight/metrics.csv").read_text().splitlines()
    b = (tmp_path / "split/metrics.csv").read_text().splitlines()
    assert [r.split(",")[:3] for r in a] == [r.split(",")[:3] for r in b] and len(a) == 10


def test_evaluation_and_exports_do_not_change_training(tmp_path: Path) -> None:
    """Held-out evaluation and exports run on a forked RNG: saving and evaluating every step
    (both drawing random numbers) trains the same weights as never doing either."""
    _run(Cfg(str(tmp_path / "plain")))

    def noisy_eval() -> dict[str, float]:
        return {"val_x": float(torch.rand(()))}

    _run(Cfg(str(tmp_path / "busy"), save_every=1, eval_every=1), evaluate=noisy_eval,
         export_draws=True)
    assert _same(_weights(tmp_path / "plain"), _weights(tmp_path / "busy"))
    rows = (tmp_path / "busy/metrics.csv").read_text().splitlines()
    assert rows[0].endswith(",items_per_s,elapsed_s,val_x") and all(
        r.split(",")[-1] for r in rows[1:])


def test_resume_errors_name_the_file(tmp_path: Path) -> None:
    _run(Cfg(str(tmp_path), stop_at=3))
    with pytest.raises(CheckpointError) as err:
        _run(Cfg(str(tmp_path)), width=16)  # another model configuration
    msg = str(err.value)
    assert f"cannot resume from {tmp_path / 'ckpt'}" in msg and "model.safetensors" in msg
    assert "has shape (8, 3) but the config expects (16, 3)" in msg and "resume=false" in msg
    opt = tmp_path / "ckpt" / "optimizer.safetensors"
    opt.write_bytes(opt.read_bytes()[:100])
    with pytest.raises(CheckpointError, match=r"optimizer\.safetensors: unreadable or truncated"):
        _run(Cfg(str(tmp_path)))
    (tmp_path / "ckpt" / "state.json").write_text("{")
    with pytest.raises(CheckpointError, match=r"state\.json: not a training state"):
        _run(Cfg(str(tmp_path)))
    _run(Cfg(str(tmp_path), resume=False))  # the way out the messages name
    assert (tmp_path / "final").is_dir()


def test_rows_a_crashed_run_logged_past_its_checkpoint_are_dropped(tmp_path: Path) -> None:
    _run(Cfg(str(tmp_path), stop_at=4))
    csv = tmp_path / "metrics.csv"
    with csv.open("a") as fh:  # as if the run had gone on to step 6 and then been killed
        fh.write("5,1e-3,9.0,1.0,1.0\n6,1e-3,9.0,1.0,1.0\n")
    _run(Cfg(str(tmp_path)))
    steps = [int(r.split(",")[0]) for r in csv.read_text().splitlines()[1:]]
    assert steps == list(range(1, 10))


def test_checkpoint_folders_are_replaced_whole(tmp_path: Path) -> None:
    folder = tmp_path / "ckpt"
    R.replace_folder(folder, lambda d: (d / "state.json").write_text("{}"))

    def crash(d: Path) -> None:
        (d / "model.safetensors").write_text("half")
        raise OSError("killed")

    with pytest.raises(OSError):
        R.replace_folder(folder, crash)
    assert sorted(p.name for p in folder.iterdir()) == ["state.json"]  # the old one, whole
    folder.rename(tmp_path / ".ckpt.previous")  # a crash between the two renames
    assert R.has_checkpoint(folder) and (folder / "state.json").is_file()


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("corpus")
    rng = np.random.default_rng(0)
    for i in range(4):
        j = np.cumsum(rng.normal(scale=0.01, size=(70, 22, 3)), 0) + np.array([0, 0, 1.0])
        Motion(j.astype(np.float32), 30.0).save(root / f"seed_{i:06d}.npz")
    return root


def _tok_args(corpus: Path, out: Path, *extra: str) -> list[str]:
    return [f"data={corpus}", "heldout=null", "cmu=null", "representation=joints66",
            f"out={out}", "tokenizer.width=16", "tokenizer.depth=1", "batch_size=4",
            "window=32", "stride=16", "warmup=2", "progress=false", "threads=1", *extra]


def test_tokenizer_cli_refuses_zero_steps_and_batch(corpus: Path, tmp_path: Path, capsys
                                                    ) -> None:
    from msq.cli import main

    assert main(["train-tokenizer", *_tok_args(corpus, tmp_path, "steps=0")]) == 1
    assert "steps=0: expected a positive number of optimizer steps" in capsys.readouterr().err
    assert main(["train-tokenizer", *_tok_args(corpus, tmp_path, "steps=2",
                                               "batch_size=0")]) == 1
    assert "batch_size=0: expected at least 1 item" in capsys.readouterr().err
    assert not (tmp_path / "final").exists()


def test_ctrl_c_of_the_tokenizer_command(corpus: Path, tmp_path: Path) -> None:
    """A real SIGINT to `python -m msq.train.train_tokenizer`: one line, no traceback, exit
    130, a checkpoint to resume and `latest/`, no `final/`."""
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(REPO))
    cmd = [sys.executable, "-m", "msq.train.train_tokenizer",
           *_tok_args(corpus, tmp_path, "steps=100000", "log_every=1", "save_every=100000")]
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (tmp_path / "metrics.csv").is_file() or len(
                (tmp_path / "metrics.csv").read_text().splitlines()) < 3:
            assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    line = [r for r in err.splitlines() if r.startswith("interrupted at step")]
    assert len(line) == 1 and line[0].endswith("; resume with the same command")
    step = int(line[0].split()[3].rstrip(";"))
    assert json.loads((tmp_path / "ckpt/state.json").read_text())["step"] == step >= 2
    assert (tmp_path / "latest/config.json").is_file() and not (tmp_path / "final").exists()


def test_tokenizer_resume_with_another_representation_names_the_file(corpus: Path,
                                                                      tmp_path: Path,
                                                                      capsys) -> None:
    from msq.cli import main

    assert main(["train-tokenizer", *_tok_args(corpus, tmp_path, "steps=4", "stop_at=1")]) == 0
    args = _tok_args(corpus, tmp_path, "steps=4")
    args[args.index("representation=joints66")] = "representation=h3d263"
    assert main(["train-tokenizer", *args]) == 1
    err = capsys.readouterr().err
    assert f"cannot resume from {tmp_path / 'ckpt'}" in err
    assert str(tmp_path / "ckpt" / "model.safetensors") in err and "has shape" in err
