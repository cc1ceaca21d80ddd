"""The tokenizer training loop: exact resume, outputs, the CLI, and DDP replicas (2 CPU ranks)."""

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

from msq.motion import Motion
from msq.tokenizer import MSQTokenizer
from msq.train.loop import lr_at
from msq.train.train_tokenizer import train, train_config

REPO = Path(__file__).resolve().parents[3]


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> Path:
    """Four small random-walk motions (30 fps): enough windows for a few batches."""
    root = tmp_path_factory.mktemp("corpus")
    rng = np.random.default_rng(0)
    for i in range(4):
        j = np.cumsum(rng.normal(scale=0.01, size=(70, 22, 3)), 0) + np.array([0, 0, 1.0])
        Motion(j.astype(np.float32), 30.0).save(root / f"seed_{i:06d}.npz")
    return root


def _args(corpus: Path, out: Path, steps: int, *extra: str) -> list[str]:
    return [f"data={corpus}", "heldout=null", "cmu=null", "representation=joints66",
            f"out={out}", f"steps={steps}", "tokenizer.width=16", "tokenizer.depth=1",
            "batch_size=4", "window=32", "stride=16", "warmup=2", "log_every=1", "save_every=100",
            "progress=false", "threads=1", "ema=0.9", *extra]


def test_lr_schedule() -> None:
    cfg = train_config(["steps=100", "warmup=10", "lr=1e-3", "min_lr=1e-5"])
    assert lr_at(cfg, 0) == pytest.approx(1e-4) and lr_at(cfg, 9) == pytest.approx(1e-3)
    assert lr_at(cfg, 100) == pytest.approx(1e-5)
    assert all(lr_at(cfg, s) >= lr_at(cfg, s + 1) for s in range(10, 100))


def test_resume_is_bit_identical(corpus: Path, tmp_path: Path) -> None:
    # 16 windows / 4 = 4 batches per epoch: 10 steps cross two epoch boundaries
    train(train_config(_args(corpus, tmp_path / "a", 10)))
    # a wall budget of ~0 stops (and checkpoints) after the first step, then resume
    train(train_config(_args(corpus, tmp_path / "b", 10, "max_minutes=1e-9")))
    assert json.loads((tmp_path / "b/ckpt/state.json").read_text())["step"] == 1
    train(train_config(_args(corpus, tmp_path / "b", 10, "stop_at=5")))  # to step 5, mid-epoch
    train(train_config(_args(corpus, tmp_path / "b", 10)))
    for name in ("ckpt/model.safetensors", "ckpt/ema.safetensors", "final/model.safetensors"):
        a, b = load_file(str(tmp_path / "a" / name)), load_file(str(tmp_path / "b" / name))
        assert a and a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a), name
    opt_a = load_file(str(tmp_path / "a/ckpt/optimizer.safetensors"))
    opt_b = load_file(str(tmp_path / "b/ckpt/optimizer.safetensors"))
    assert opt_a and opt_a.keys() == opt_b.keys()
    assert all(torch.equal(opt_a[k], opt_b[k]) for k in opt_a)


def test_outputs_and_normalisation(corpus: Path, tmp_path: Path) -> None:
    final = train(train_config(_args(corpus, tmp_path, 3)))
    rows = (tmp_path / "metrics.csv").read_text().splitlines()
    assert rows[0].startswith("step,lr,loss") and len(rows) == 4
    assert (tmp_path / "curves.png").stat().st_size > 1000
    model = MSQTokenizer.from_pretrained(final)
    allj = np.concatenate([Motion.load(p).joints.reshape(-1, 66) for p in sorted(
        corpus.glob("*.npz"))])
    np.testing.assert_allclose(model.mean.numpy(), allj.mean(0), atol=1e-4)
    # optimizer state is plain tensors: loadable without pickle
    state = json.loads((tmp_path / "ckpt/state.json").read_text())
    assert state["step"] == 3 and state["param_groups"][0]["lr"] > 0


def test_root_relative_statistics_are_of_the_relative_joints(corpus: Path, tmp_path: Path) -> None:
    """With tokenizer.root_relative the stored mean/std are those of pelvis + pelvis-relative
    joints (not of the raw positions), the flag travels in config.json, and the raw-feature
    mean the tasks use (`feature_mean`) is still the raw one."""
    final = train(train_config(_args(corpus, tmp_path, 2, "tokenizer.root_relative=true")))
    model = MSQTokenizer.from_pretrained(final)
    assert model.config.root_relative
    allj = np.concatenate([Motion.load(p).joints for p in sorted(corpus.glob("*.npz"))])
    rel = np.concatenate([allj[:, :1], allj[:, 1:] - allj[:, :1]], 1).reshape(-1, 66)
    np.testing.assert_allclose(model.mean.numpy(), rel.mean(0), atol=1e-4)
    np.testing.assert_allclose(model.std.numpy(), np.maximum(rel.std(0), 0.01), atol=1e-4)
    np.testing.assert_allclose(model.feature_mean.numpy(), allj.reshape(-1, 66).mean(0),
                               atol=1e-4)


def test_cli_and_reconstruct(corpus: Path, tmp_path: Path, capsys) -> None:
    from msq.cli import main

    assert main(["train-tokenizer", *_args(corpus, tmp_path / "t", 2)]) == 0
    src = sorted(corpus.glob("*.npz"))[0]
    out = tmp_path / "rec.npz"
    assert main(["reconstruct", f"checkpoint={tmp_path / 't/final'}", f"input={src}",
                 f"out={out}"]) == 0
    assert "MPJPE" in capsys.readouterr().out
    rec = Motion.load(out)
    assert rec.joints.shape == Motion.load(src).joints.shape and rec.meta["mpjpe_mm"] > 0


def test_ddp_two_cpu_ranks_stay_identical(corpus: Path, tmp_path: Path) -> None:
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(REPO))
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           "-m", "msq.train.train_tokenizer",
           *_args(corpus, tmp_path, 3, "batch_size=2")]
    res = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=90)
    assert res.returncode == 0, res.stderr[-3000:]
    sums = json.loads((tmp_path / "replicas.json").read_text())
    assert len(sums) == 2 and sums[0] == sums[1]
    assert "2 process(es)" in res.stdout


def test_a_decoder_fine_tune_keeps_every_id(corpus: Path, tmp_path: Path) -> None:
    """init= + finetune=decoder: the encoders and FSQ do not move, so every motion keeps its
    ids (bundles trained on them stay valid), the decoder does, the statistics are the init's
    and the new loss weight is in the config."""
    first = train(train_config(_args(corpus, tmp_path / "a", 3)))
    tuned = train(train_config(_args(corpus, tmp_path / "b", 6, f"init={first}",
                                     "finetune=decoder", "loss_weights={velocity_weight: 2.0}",
                                     "lr=1e-2")))
    a, b = MSQTokenizer.from_pretrained(first), MSQTokenizer.from_pretrained(tuned)
    sa, sb = a.state_dict(), b.state_dict()
    moved = [k for k in sa if not torch.equal(sa[k], sb[k])]
    assert moved and all(k.startswith("decoder.") for k in moved)
    assert b.config.velocity_weight == 2.0 and torch.equal(a.mean, b.mean)
    feats = torch.from_numpy(a.representation.encode(Motion.load(
        sorted(corpus.glob("*.npz"))[0]).joints))[None]
    assert all(torch.equal(x, y) for x, y in zip(a.encode(feats), b.encode(feats), strict=True))
    with pytest.raises(ValueError, match="frozen_scales= and loss_weights= need init=DIR"):
        train(train_config(_args(corpus, tmp_path / "c", 2, "finetune=decoder")))
    with pytest.raises(ValueError, match=r"loss_weights: unknown \['width'\]"):
        train(train_config(_args(corpus, tmp_path / "d", 2, f"init={first}",
                                 "loss_weights={width: 2}")))


def test_frozen_scales_keep_the_coarse_ids_and_train_the_rest(corpus: Path, tmp_path: Path
                                                              ) -> None:
    """init= + frozen_scales=3: the first three scales' encoders and FSQ do not move, so those
    scales' ids are the init's on every motion, while the finer scales and the decoder train
    (their ids change); out-of-range K is refused before any training."""
    first = train(train_config(_args(corpus, tmp_path / "a", 3)))
    tuned = train(train_config(_args(corpus, tmp_path / "b", 6, f"init={first}",
                                     "frozen_scales=3", "lr=1e-2")))
    a, b = MSQTokenizer.from_pretrained(first), MSQTokenizer.from_pretrained(tuned)
    sa, sb = a.state_dict(), b.state_dict()
    moved = {k.split(".")[0] + "." + k.split(".")[1] for k in sa if not torch.equal(sa[k], sb[k])}
    assert not moved & {f"{m}.{i}" for m in ("encoders", "quantizers") for i in range(3)}
    assert {"encoders.3", "encoders.5", "quantizers.4"} <= moved
    assert any(k.startswith("decoder.") for k in sa if not torch.equal(sa[k], sb[k]))
    changed = []
    for path in sorted(corpus.glob("*.npz")):
        feats = torch.from_numpy(a.representation.encode(Motion.load(path).joints))[None]
        ia, ib = a.encode(feats), b.encode(feats)
        assert all(torch.equal(ia[s], ib[s]) for s in range(3))
        changed.append(any(not torch.equal(ia[s], ib[s]) for s in range(3, 6)))
    assert any(changed)
    for bad in ("6", "-1"):
        with pytest.raises(ValueError, match=f"frozen_scales={bad}: expected an integer in 0..5"):
            train(train_config(_args(corpus, tmp_path / "c", 2, f"init={first}",
                                     f"frozen_scales={bad}")))
    with pytest.raises(ValueError, match="frozen_scales=2 goes with finetune=all"):
        train(train_config(_args(corpus, tmp_path / "d", 2, f"init={first}", "frozen_scales=2",
                                 "finetune=decoder")))
