"""Bad inputs to every `msq` verb, in-process: each is refused with exit code 1 and one line that
says what was wrong (no traceback), before any model is loaded where the check needs none, and
leaves no output (nor a half-written `.part` file) behind. The tiny inputs are made once."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

import msq.tokenizer
import msq.transformer_io
from msq.cli import main
from msq.motion import Motion
from msq_hsi.paths import CHECKOUT
from tests.msq.tasks_helpers import walk_motion

TOKENIZER = CHECKOUT / "checkpoints" / "msq-h3d263"


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("bad inputs (msq)")
    walk = walk_motion(61)
    walk.save(d / "walk.npz")
    walk_motion(5).save(d / "short.npz")
    (d / "text.npz").write_text("hello, this is not an npz\n")
    (d / "empty.npz").write_bytes(b"")
    (d / "text.npy").write_text("not numpy")
    (d / "notes.txt").write_text("x")
    (d / "garbage.bvh").write_text("hello world\n")
    (d / "blocker").write_text("a file where a folder should be")
    np.savez(d / "norate.npz", joints=walk.joints)
    np.savez(d / "bones.npz", joints=np.zeros((10, 21, 3), np.float32), fps=20.0)
    np.save(d / "shape5.npy", np.zeros((10, 5), np.float32))
    t = np.arange(40) / 20.0
    traj = np.stack([1.2 * t, 0.1 * t, np.full_like(t, 0.9)], 1)
    np.save(d / "traj.npy", traj)
    np.save(d / "traj2.npy", traj[:, :2])
    np.save(d / "traj_cm.npy", traj * 100)
    np.save(d / "traj_long.npy", np.repeat(traj[:1], 300, 0))
    corpus = d / "corpus"
    corpus.mkdir()
    rng = np.random.default_rng(0)
    for i in range(4):
        j = np.cumsum(rng.normal(scale=0.01, size=(70, 22, 3)), 0) + np.array([0, 0, 1.0])
        Motion(j.astype(np.float32), 30.0, text="a person walks").save(corpus / f"m{i}.npz")
    # a tokenizer whose weights had 4 KB overwritten by 0xFF
    damaged = d / "damaged tokenizer"
    shutil.copytree(TOKENIZER, damaged)
    weights = bytearray((damaged / "model.safetensors").read_bytes())
    weights[len(weights) // 2: len(weights) // 2 + 4096] = b"\xff" * 4096
    (damaged / "model.safetensors").write_bytes(bytes(weights))
    return d


@pytest.fixture
def no_models(monkeypatch):
    """Loading any model is a test failure: the error had to come first."""
    def refuse(*args, **kwargs):
        raise AssertionError("a model was loaded before the bad input was refused")

    monkeypatch.setattr(msq.transformer_io, "load_generator", refuse)
    monkeypatch.setattr(msq.tokenizer.MSQTokenizer, "from_pretrained", classmethod(refuse))


def _run(argv: list[str], inputs: Path, out: Path, capsys) -> tuple[int, str]:
    argv = [a.replace("{IN}", str(inputs)).replace("{OUT}", str(out)) for a in argv]
    rc = main(argv)
    return rc, capsys.readouterr().err


def _nothing_left(inputs: Path, out: Path, before: set[str]) -> None:
    assert sorted(p.name for p in out.rglob("*")) == [], "output left behind"
    now = {p.name for p in inputs.rglob("*")}
    assert now == before, f"files appeared among the inputs: {sorted(now - before)}"


W = "input={IN}/walk.npz"
TOK = ["data={IN}/corpus", "heldout=null", "cmu=null", "representation=joints66",
       "tokenizer.width=16", "tokenizer.depth=1", "batch_size=4", "window=32", "stride=16",
       "warmup=2", "progress=false", "threads=1", "steps=2", "out={OUT}/t"]
EV = ["data={IN}/corpus", "heldout=null", "progress=false", "threads=1", "steps=2",
      "batch_size=2", "out={OUT}/t"]
TF = ["data={IN}/corpus", "heldout=null", "progress=false", "threads=1", "steps=2",
      "batch_size=2", "out={OUT}/t"]
ET = ["heldout={IN}/corpus", "limit=2", "sections=[t2m]", "out={OUT}/e"]

# (argv, the one-line message); none of these may load a model
BEFORE_LOADING = [
    # -- the list: garbage successes, raw tracebacks, misleading messages
    (["convert", W, "output={OUT}/a.npz", "resample=0"],
     "resample=0: expected a positive frame rate"),
    (["convert", W, "output={OUT}/a.npz", "resample=-5"],
     "resample=-5: expected a positive frame rate"),
    (["convert", W, "output={OUT}/a.xyz"],
     "output={OUT}/a.xyz: expected a file name ending in .npz or .bvh (got '.xyz')"),
    (["reconstruct", f"checkpoint={TOKENIZER}", W, "out={OUT}/rec.xyz"],
     "out={OUT}/rec.xyz: expected a file name ending in .npz (got '.xyz')"),
    (["generate", "text=a person walks", "temperature=-1", "out={OUT}/g.npz"],
     "temperature=-1: expected a number >= 0 (0 = greedy"),
    (["convert", W, "output={IN}/blocker/a.npz"],
     "cannot write output={IN}/blocker/a.npz: {IN}/blocker is a file, not a folder"),
    (["reconstruct", f"checkpoint={TOKENIZER}", W, "out={IN}/blocker/r.npz"],
     "cannot write out={IN}/blocker/r.npz: {IN}/blocker is a file, not a folder"),
    (["generate", "text=a person walks", "out={IN}/blocker/g.npz"],
     "cannot write out={IN}/blocker/g.npz: {IN}/blocker is a file, not a folder"),
    (["convert", "input={IN}/empty.npz", "output={OUT}/a.npz"],
     "{IN}/empty.npz: the file is empty (0 bytes); expected a Motion NPZ"),
    (["info", "input={IN}/empty.npz"], "the file is empty (0 bytes)"),
    (["convert", "input={IN}/text.npz", "output={OUT}/a.npz"],
     "{IN}/text.npz: not an NPZ (zip) file; expected a Motion NPZ"),
    (["inpaint", "source={IN}/norate.npz", "out={OUT}/i.npz"],
     "{IN}/norate.npz stores no frame rate: the model expects 20 fps; pass fps=RATE"),
    (["generate", "text=a person walks", "length=-3", "out={OUT}/g.npz"],
     "length=-3: expected a positive number of frames"),
    (["generate", "text=a person walks", "length=400", "out={OUT}/g.npz"],
     "length=400 frames: the model supports 4..196 frames"),
    (["control", "trajectory={IN}/traj.npy", "length=5", "out={OUT}/c.npz"],
     "length=5 is shorter than the trajectory (40 frames)"),
    (["control", "trajectory={IN}/traj.npy", "length=500", "out={OUT}/c.npz"],
     "length=500 frames: the model supports 4..196 frames"),
    (["train-evaluator", *EV, "data={IN}/absent"],
     "motion folder not found: {IN}/absent (make one with tools/make_caption_corpus.py"),
    (["train-tokenizer", *TOK, "steps=0"], "steps=0: expected a positive number of optimizer"),
    (["train-tokenizer", *TOK, "batch_size=0"], "batch_size=0: expected at least 1 item"),
    (["train-transformer", *TF, "batch_size=0"], "batch_size=0: expected at least 1 item"),
    (["train-evaluator", *EV, "batch_size=0"], "batch_size=0: expected at least 1 item"),
    (["train-tokenizer", *TOK, "representation=quat"],
     "representation='quat': expected one of ['h3d263', 'joints66']"),
    # -- our own round: keys and values
    (["convert", "output={OUT}/a.npz"], "convert: missing input="),
    (["convert", "{IN}/walk.npz", "output={OUT}/a.npz"], "expected key=value arguments"),
    (["convert", "inptu={IN}/walk.npz", "output={OUT}/a.npz"],
     "unknown key inptu=; did you mean input=?"),
    (["convert", W, "output={OUT}/a.npz", "fps=fast"], "fps=fast: expected a value of type float"),
    (["convert", W, "output={OUT}/a.npz", "fps=0"], "fps=0: expected a positive frame rate"),
    (["convert", W, "output={OUT}/a"],
     "expected a file name ending in .npz or .bvh (got no suffix)"),
    (["convert", "input={IN}/notes.txt", "output={OUT}/a.npz"], "unknown motion format '.txt'"),
    (["convert", "input={IN}/garbage.bvh", "output={OUT}/a.npz"], "no MOTION section"),
    (["convert", "input={IN}/text.npy", "output={OUT}/a.npz"],
     "{IN}/text.npy: not a .npy array file (not a NumPy file)"),
    (["convert", "input={IN}/shape5.npy", "output={OUT}/a.npz"],
     "a HumanML3D (T, 22, 3) joints or (T, 263) features array, got shape (10, 5)"),
    (["convert", "input={IN}/bones.npz", "output={OUT}/a.npz"],
     "joints: expected shape (T, 22, 3) in SMPL joint order, got (10, 21, 3)"),
    (["convert", W, "output={OUT}/a.npz", "input.x=1"],
     "input.x=: input is a str key, not a group with keys of its own"),
    (["info"], "info: missing input="),
    (["info", "input={IN}/walk.npz", "colour=red"], "unknown key colour="),
    (["compose", "a={IN}/walk.npz"], "compose: missing b=, out=; usage: msq compose"),
    (["compose", "a={IN}/walk.npz", "b={IN}/walk.npz", f"checkpoint={TOKENIZER}",
      "out={OUT}/c.npz", "mode=diagonal"], "mode='diagonal'; expected one of"),
    (["compose", "a={IN}/walk.npz", "b={IN}/walk.npz", f"checkpoint={TOKENIZER}",
      "out={OUT}/c.npz", "at=2"], "at=2: expected a fraction in [0, 1]"),
    (["compose", "a={IN}/absent.npz", "b={IN}/walk.npz", f"checkpoint={TOKENIZER}",
      "out={OUT}/c.npz"], "a={IN}/absent.npz: motion file not found"),
    (["compose", "a={IN}/walk.npz", "b={IN}/walk.npz", f"checkpoint={TOKENIZER}",
      "out={OUT}/c.npz", "video={OUT}/c.gif"], "expected a file name ending in .mp4"),
    (["generate", "text= ", "out={OUT}/g.npz"], "text is empty"),
    (["generate", "text=walk", "num=0", "out={OUT}/g.npz"], "num=0: expected at least 1"),
    (["generate", "text=walk", "steps=0", "out={OUT}/g.npz"], "steps=0: expected at least 1"),
    (["generate", "text=walk", "top_k=0", "out={OUT}/g.npz"], "top_k=0: expected at least 1"),
    (["generate", "text=walk", "cfg=-2", "out={OUT}/g.npz"], "cfg=-2: expected a guidance"),
    (["generate", "text=walk", "temperature=nan", "out={OUT}/g.npz"], "temperature=nan"),
    (["generate", "text=walk", "seed=abc", "out={OUT}/g.npz"],
     "seed=abc: expected a value of type int"),
    (["generate", "text=walk", "out={OUT}"], "out={OUT}: expected a file name ending in .npz"),
    (["generate", "text=walk", "out={OUT}/g.npz", "video={IN}/blocker/g.mp4"],
     "cannot write video={IN}/blocker/g.mp4"),
    (["control", "trajectory={IN}/absent.npy", "out={OUT}/c.npz"],
     "trajectory file not found: {IN}/absent.npy"),
    (["control", "trajectory={IN}/traj2.npy", "out={OUT}/c.npz"],
     "expected a (T, 3) array of pelvis positions (metres, z-up), got shape (40, 2)"),
    (["control", "trajectory={IN}/traj.npy", "heading=sideways", "out={OUT}/c.npz"],
     "heading='sideways': expected one of ['travel', 'none']"),
    (["control", "trajectory={IN}/traj.npy", "root=pelvis", "out={OUT}/c.npz"],
     "root='pelvis': expected one of ['generated', 'trajectory', 'tokens']"),
    (["control", "trajectory={IN}/traj.npy", "pelvis_tokens=best", "out={OUT}/c.npz"],
     "pelvis_tokens='best': expected one of ['fit', 'encode']"),
    (["control", "trajectory={IN}/traj.npy", "fit_iters=-1", "out={OUT}/c.npz"],
     "fit_iters=-1: expected a whole number of fitting steps from 0 (no fitting) to 10000"),
    (["control", "trajectory={IN}/traj.npy", "foot_fit_iters=20000", "out={OUT}/c.npz"],
     "foot_fit_iters=20000: expected a whole number of fitting steps from 0"),
    (["generate", "text=walk", "foot_fit_iters=-3", "out={OUT}/g.npz"],
     "foot_fit_iters=-3: expected a whole number of fitting steps from 0"),
    (["inpaint", "source={IN}/walk.npz", "fit_reg=-1", "out={OUT}/i.npz"],
     "fit_reg=-1.0: expected a finite weight >= 0"),
    (["control", "trajectory={IN}/traj_long.npy", "out={OUT}/c.npz"],
     "trajectory length=300 frames: the model supports 4..196 frames"),
    (["inpaint", "source={IN}/walk.npz", "mode=middle", "out={OUT}/i.npz"],
     "mode='middle': expected one of ['prefix', 'suffix', 'inbetween', 'upper', 'lower']"),
    (["inpaint", "source={IN}/walk.npz", "keep=1.5", "out={OUT}/i.npz"],
     "keep=1.5: expected the fraction of frames kept"),
    (["inpaint", "source={IN}/text.npz", "out={OUT}/i.npz"], "not an NPZ (zip) file"),
    (["inpaint", "source={IN}/walk.npz", "fps=-1", "out={OUT}/i.npz"], "fps=-1: expected"),
    (["edit", "source={IN}/walk.npz", "out={OUT}/e.npz"], "edit: missing text="),
    (["edit", "source={IN}/walk.npz", "text=walk faster", "out={OUT}/e.bvh"],
     "expected a file name ending in .npz (got '.bvh')"),
    (["train-tokenizer", *TOK, "data={IN}/notes.txt"],
     "{IN}/notes.txt: not an NPZ (zip) file; expected a folder of Motion NPZ"),
    (["train-tokenizer", *TOK, "tokenizer.width=0"], "tokenizer.width=0: expected > 0"),
    (["train-tokenizer", *TOK, "threads=-1"], "threads=-1: expected >= 0"),
    (["train-tokenizer", *TOK, "ema=1.5"], "ema=1.5: expected a decay in [0, 1)"),
    (["train-tokenizer", *TOK, "out={IN}/blocker/t"],
     "cannot write into out={IN}/blocker/t: {IN}/blocker is a file, not a folder"),
    (["train-transformer", *TF, "transformer.width=0"], "transformer.width=0: expected > 0"),
    (["train-transformer", *TF, "length_weight=-1"], "length_weight=-1.0: expected >= 0"),
    (["train-transformer", *TF, "max_frames=0"], "max_frames=0: expected > 0"),
    (["train-transformer", *TF, "data={IN}/absent"],
     "data={IN}/absent: token data folder not found (make one with tools/make_caption_corpus"),
    (["train-evaluator", *EV, "model.embed_dim=0"], "model.embed_dim=0: expected > 0"),
    (["evaluate-tasks", *ET, "temperature=-1"], "temperature=-1.0: expected a number >= 0"),
    (["evaluate-tasks", *ET, "limit=1"], "limit=1: expected at least 2"),
    (["evaluate-tasks", *ET, "out={IN}/blocker/e"], "cannot write out={IN}/blocker/e.json"),
    (["reconstruct", "input={IN}/walk.npz"], "reconstruct: missing checkpoint="),
    (["reconstruct", f"checkpoint={TOKENIZER}", W, "fps=0"], "fps=0: expected a positive"),
    (["reconstruct", f"checkpoint={TOKENIZER}", W, "render={OUT}/r.gif"],
     "render={OUT}/r.gif: expected a file name ending in .mp4"),
    (["reconstruct", f"checkpoint={TOKENIZER}", W, "scales=all"],
     "scales=all: expected a value of type list[int] | None"),
    # -- round 2: AdamW's own check was an IndexError traceback; data_limit=0 blamed the folder
    (["train-tokenizer", *TOK, "betas=[0.9]"],
     "betas=[0.9]: expected two decays [beta1, beta2] in [0, 1)"),
    (["train-transformer", *TF, "betas=[0.9, 1.5]"], "betas=[0.9, 1.5]: expected two decays"),
    (["train-tokenizer", *TOK, "data_limit=0"], "data_limit=0: expected at least 1 file"),
    (["train-evaluator", *EV, "data_limit=0"], "data_limit=0: expected at least 1 file"),
    # a window longer than every motion: a size-mismatch traceback at step 1 (and a metrics.csv)
    (["train-tokenizer", *TOK, "window=1000"],
     "window=1000 frames is longer than every training motion (the longest has"),
    # refused before the token caches are written into out/cache
    (["train-transformer", *TF, "transformer.position=rotary"],
     "transformer.position='rotary': expected sinusoidal or learned"),
    # the regeneration's settings are checked even when reharmonise=false (were ignored)
    (["compose", "a={IN}/walk.npz", "b={IN}/walk.npz", f"checkpoint={TOKENIZER}",
      "out={OUT}/c.npz", "window=-1"], "compose: window=-1: expected the re-masked fraction"),
    (["compose", "a={IN}/walk.npz", "b={IN}/walk.npz", f"checkpoint={TOKENIZER}",
      "out={OUT}/c.npz", "width=0"], "compose: width=0: expected at least 1 scale"),
    (["compose", "a={IN}/walk.npz", "b={IN}/walk.npz", f"checkpoint={TOKENIZER}",
      "out={OUT}/c.npz", "reharmonise=true", "steps=0"],
     "compose: steps=0: expected at least 1 sampling iteration"),
]


@pytest.mark.parametrize("argv, message", BEFORE_LOADING,
                         ids=[f"{a[0]}-{i}" for i, (a, _) in enumerate(BEFORE_LOADING)])
def test_refused_in_one_line_before_loading(argv, message, inputs, tmp_path, capsys,
                                            no_models) -> None:
    out = tmp_path / "out (1)"
    out.mkdir()
    before = {p.name for p in inputs.rglob("*")}
    rc, err = _run(argv, inputs, out, capsys)
    message = message.replace("{IN}", str(inputs)).replace("{OUT}", str(out))
    assert rc == 1, err
    assert message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and err.startswith(f"msq {argv[0]}: error: ")
    _nothing_left(inputs, out, before)


# refused once the model is read: the damaged or wrong checkpoint is the bad input
AFTER_LOADING = [
    (["reconstruct", "checkpoint={IN}/damaged tokenizer", W, "out={OUT}/r.npz"],
     "model.safetensors: damaged weights, tensor"),
    (["reconstruct", "checkpoint=checkpoints/msq-t2m", W, "out={OUT}/r.npz"],
     "expected a JSON object with \"format\": \"msq-tokenizer\""),
    (["reconstruct", f"checkpoint={TOKENIZER}", W, "scales=[9]", "out={OUT}/r.npz"],
     "scales=[9]: expected 0-based scale indices below 6"),
    (["generate", "text=walk", f"checkpoint={TOKENIZER}", "out={OUT}/g.npz"],
     "this folder is \"msq-tokenizer\""),
    (["compose", "a={IN}/walk.npz", "b={IN}/walk.npz", f"checkpoint={TOKENIZER}",
      "out={OUT}/c.npz", "mode=spatial", "scale=9"], "scale=9: expected the number of scales"),
]


@pytest.mark.parametrize("argv, message", AFTER_LOADING,
                         ids=[f"{a[0]}-{i}" for i, (a, _) in enumerate(AFTER_LOADING)])
def test_bad_checkpoints_are_refused_in_one_line(argv, message, inputs, tmp_path,
                                                 capsys) -> None:
    out = tmp_path / "out"
    out.mkdir()
    before = {p.name for p in inputs.rglob("*")}
    rc, err = _run(argv, inputs, out, capsys)
    assert rc == 1 and message in err and "Traceback" not in err, err
    assert len(err.strip().splitlines()) == 1
    _nothing_left(inputs, out, before)


def test_upper_case_suffixes_are_honoured(inputs, tmp_path, capsys) -> None:
    out = tmp_path / "out"
    assert main(["convert", f"input={inputs / 'walk.npz'}", f"output={out / 'UP.NPZ'}"]) == 0
    assert f"-> {out / 'UP.NPZ'}:" in capsys.readouterr().out
    assert sorted(p.name for p in out.iterdir()) == ["UP.NPZ"]
    assert Motion.load(out / "UP.NPZ").num_frames == 61
    assert main(["reconstruct", f"checkpoint={TOKENIZER}", f"input={inputs / 'walk.npz'}",
                 f"out={out / 'REC.NPZ'}"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["REC.NPZ", "UP.NPZ"]
    assert main(["convert", f"input={inputs / 'walk.npz'}", f"output={out / 'UP.BVH'}"]) == 0
    assert (out / "UP.BVH").read_text().startswith("HIERARCHY")


def test_inpaint_with_fps_reads_a_file_without_a_rate(inputs, tmp_path, capsys) -> None:
    """`fps=` is the rate of a Motion NPZ that stores none (it used to say "missing key(s)
    ['fps']"); the file is then resampled to the model's rate."""
    out = tmp_path / "i.npz"
    assert main(["inpaint", f"source={inputs / 'norate.npz'}", "fps=20", f"out={out}",
                 "steps=1"]) == 0, capsys.readouterr().err
    assert Motion.load(out).num_frames == 60


def test_a_truncated_optimizer_state_is_refused_on_resume(inputs, tmp_path, capsys) -> None:
    torch.set_num_threads(1)
    args = [a.replace("{IN}", str(inputs)).replace("{OUT}", str(tmp_path)) for a in TOK]
    assert main(["train-tokenizer", *args, "steps=4", "stop_at=1"]) == 0
    assert (tmp_path / "t" / "latest").is_dir() and not (tmp_path / "t" / "final").exists()
    opt = tmp_path / "t" / "ckpt" / "optimizer.safetensors"
    opt.write_bytes(opt.read_bytes()[:100])
    capsys.readouterr()
    assert main(["train-tokenizer", *args, "steps=4"]) == 1
    err = capsys.readouterr().err
    assert f"cannot resume from {tmp_path / 't' / 'ckpt'} (resume=true)" in err
    assert "optimizer.safetensors: unreadable or truncated" in err and "Traceback" not in err
    assert not (tmp_path / "t" / "final").exists()
    # another representation on resume: named, not a traceback
    assert main(["train-tokenizer", *args[:-1], "steps=4", f"out={tmp_path / 't'}",
                 "representation=h3d263"]) == 1
    assert "cannot resume from" in capsys.readouterr().err


def test_shared_value_lists_match_the_task_modules() -> None:
    """msq.task_configs checks before torch is imported; its lists are the tasks' own."""
    import importlib

    from msq.sampling import PRECISIONS
    from msq.task_configs import PRECISIONS as EARLY
    from msq.tasks.cli import INPAINT_MODES
    from msq.tasks.inpaint import MODES

    assert tuple(EARLY) == tuple(PRECISIONS) and tuple(INPAINT_MODES) == tuple(MODES)
    # the control lists live in msq.task_configs and the task module checks with those
    module = importlib.import_module("msq.tasks.control")   # msq.tasks.control is a function
    assert module.ROOTS == ("generated", "trajectory", "tokens")
    assert module.HEADINGS == ("travel", "none") and module.PELVIS_TOKENS == ("fit", "encode")


def test_a_batch_shorter_than_its_padding_is_reconstructed() -> None:
    """Windows padded past the longest motion of the batch (every clip shorter than the
    training window) used to fail in the loss: the decoder stops at the longest length."""
    from msq.tokenizer import MSQTokenizer, TokenizerConfig

    torch.manual_seed(0)
    tok = MSQTokenizer(TokenizerConfig(representation="joints66", width=8, depth=1))
    feats = torch.zeros(2, 64, tok.dim)
    out = tok(feats, torch.tensor([30, 40]))
    assert torch.isfinite(out.loss) and out.recon.shape[1] == 40


@pytest.mark.parametrize("module", ["affordance.train", "affordance.evaluate",
                                    "hsi.synth.crops"])
def test_python_m_entries_print_one_line(module, tmp_path) -> None:
    """`python -m MODULE` with a bad key: one line and exit 1 (was a raw traceback)."""
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-m", module, "stpes=3", f"out={tmp_path / 'o'}"],
                         capture_output=True, text=True, cwd=CHECKOUT, timeout=300)
    assert run.returncode == 1, run.stderr
    assert run.stderr.startswith(f"python -m {module}: error: unknown key stpes=")
    assert "Traceback" not in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
