"""The `msq generate | control | inpaint | edit` verbs and `msq compose reharmonise=true` end
to end on a tiny bundle saved in tmp_path: NPZ (+ MP4) outputs, summaries, and errors that leave
no output file behind."""

from __future__ import annotations

import imageio.v2 as imageio
import numpy as np
import pytest
import torch

from msq.cli import main as msq_main
from msq.config import ConfigError
from msq.motion import Motion
from msq.tasks.cli import GenerateConfig, parse
from msq.tasks.common import text_encoder
from msq.transformer_io import save_generator
from tests.msq.tasks_helpers import tiny_generator, walk_motion


@pytest.fixture(scope="module")
def bundles(tmp_path_factory):
    torch.set_num_threads(1)
    text_encoder(None)  # load MiniLM once, in setup (importing transformers takes seconds)
    root = tmp_path_factory.mktemp("bundles")
    t2m = save_generator(root / "t2m", tiny_generator(length=True))
    editor = save_generator(root / "edit", tiny_generator("edit"))
    return t2m, editor


@pytest.fixture(scope="module")
def walk_file(tmp_path_factory):
    return walk_motion(61).save(tmp_path_factory.mktemp("src") / "walk.npz")


def test_string_keys_are_verbatim():
    """Sentences with commas and quotes, paths with spaces and parentheses, and colons reach the
    config as typed; non-string keys still go through hydra (and are type-checked there)."""
    cfg = parse("generate", ['text=walk, then "turn" (twice): it\'s done', "steps=3",
                             "out=/tmp/my motions (v2)/out file.npz", "video=null"],
                GenerateConfig)
    assert cfg.text == 'walk, then "turn" (twice): it\'s done' and cfg.steps == 3
    assert cfg.out == "/tmp/my motions (v2)/out file.npz" and cfg.video is None
    with pytest.raises(ConfigError, match="steps"):
        parse("generate", ["text=x", "out=a.npz", "steps=many"], GenerateConfig)


def test_missing_keys_are_named(tmp_path, capsys):
    assert msq_main(["generate", f"out={tmp_path / 'x.npz'}"]) == 1
    assert "generate: missing text=" in capsys.readouterr().err
    assert msq_main(["control", "out=x.npz", "trajectory=absent.npy"]) == 1
    assert "trajectory file not found: absent.npy" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_generate_writes_npz_and_mp4(bundles, tmp_path, capsys):
    out, vid = tmp_path / "g.npz", tmp_path / "g.mp4"
    rc = msq_main(["generate", "text=a person walks, then it's done", "length=32", f"out={out}",
                   f"video={vid}", f"checkpoint={bundles[0]}", "steps=2", "cfg=2.0"])
    assert rc == 0, capsys.readouterr().err
    motion = Motion.load(out)
    assert motion.num_frames == 32 and motion.fps == 20.0
    assert motion.text == "a person walks, then it's done"
    reader = imageio.get_reader(vid)
    assert reader.count_frames() == 32 and reader.get_meta_data()["fps"] == pytest.approx(20.0)
    assert "32 frames at 20 fps" in capsys.readouterr().out
    # no length: the bundle's estimator decides; num=2 writes two files
    assert msq_main(["generate", "text=a person runs", f"out={tmp_path / 'n.npz'}", "num=2",
                     f"checkpoint={bundles[0]}", "steps=1"]) == 0
    assert (tmp_path / "n_0.npz").is_file() and (tmp_path / "n_1.npz").is_file()
    # precision=bf16 reaches the sampler and is recorded with the motion
    assert msq_main(["generate", "text=a person runs", "length=32", f"out={tmp_path / 'b.npz'}",
                     f"checkpoint={bundles[0]}", "steps=2", "precision=bf16"]) == 0
    assert Motion.load(tmp_path / "b.npz").meta["precision"] == "bf16"


@pytest.mark.parametrize("args, message", [
    (["text= "], "text is empty: describe the motion"),
    (["text=walk", "length=400"], "length=400 frames: the model supports"),
    (["text=walk", "length=32", "text_model=NOTMODEL"], "is not a transformers model"),
    (["text=walk", "length=32", "video=x.gif"], "video=x.gif: expected a file name ending in .mp4"),
    (["text=walk", "length=32", "precision=fp16"],
     "precision='fp16': expected one of ['fp32', 'bf16']"),
])
def test_generate_errors_leave_no_output(bundles, tmp_path, capsys, args, message):
    if "text_model=NOTMODEL" in args:
        args = [a.replace("NOTMODEL", str(tmp_path)) for a in args]
    out = tmp_path / "bad.npz"
    assert msq_main(["generate", *args, f"out={out}", f"checkpoint={bundles[0]}"]) == 1
    assert message in capsys.readouterr().err
    assert list(tmp_path.glob("bad*")) == [] and list(tmp_path.glob(".bad*")) == []


def test_control_and_its_errors(bundles, tmp_path, capsys):
    t = np.arange(40) / 20.0
    traj = np.stack([1.2 * t, 0.1 * t, np.full_like(t, 0.9)], 1)
    np.save(tmp_path / "traj.npy", traj)
    out = tmp_path / "c.npz"
    assert msq_main(["control", f"trajectory={tmp_path / 'traj.npy'}", "text=walk", f"out={out}",
                     f"checkpoint={bundles[0]}", "steps=2"]) == 0
    line = capsys.readouterr().out
    motion = Motion.load(out)
    assert motion.num_frames == 40
    assert f"mean pelvis error {motion.meta['pelvis_error_cm']:.1f} cm" in line
    np.save(tmp_path / "cm.npy", traj * 100)
    bad = tmp_path / "bad.npz"
    assert msq_main(["control", f"trajectory={tmp_path / 'cm.npy'}", f"out={bad}",
                     f"checkpoint={bundles[0]}"]) == 1
    assert "probably in cm or mm" in capsys.readouterr().err and not bad.exists()
    # too fast for a person: refused before any model is loaded (no bundle at that path)
    fast = traj.copy()
    fast[:, :2] *= 5.0                                            # 6 m/s at the same height
    np.save(tmp_path / "fast.npy", fast)
    assert msq_main(["control", f"trajectory={tmp_path / 'fast.npy'}", f"out={bad}",
                     f"checkpoint={tmp_path / 'no-bundle'}"]) == 1
    assert "asks for 6.0 m/s" in capsys.readouterr().err and not bad.exists()


def test_inpaint_cli_and_its_errors(bundles, walk_file, tmp_path, capsys):
    out = tmp_path / "i.npz"
    assert msq_main(["inpaint", f"source={walk_file}", "mode=suffix", f"out={out}",
                     f"checkpoint={bundles[0]}", "steps=2", "cleanup=true"]) == 0
    printed = capsys.readouterr().out
    assert "kept-part error" in printed and "foot cleanup: skating ratio" in printed
    meta = Motion.load(out).meta
    assert meta["mode"] == "suffix" and sum(meta["foot_cleanup"]["contacts"]) > 0
    moved = meta["kept_change_by_cleanup_mm"]            # the cleanup's cost on the kept part
    assert f"({moved:.1f} mm more after the foot cleanup)" in printed
    bad = tmp_path / "bad.npz"
    assert msq_main(["inpaint", f"source={walk_file}", "mode=prefix", "keep=0.01", f"out={bad}",
                     f"checkpoint={bundles[0]}"]) == 1
    assert "keeps no token" in capsys.readouterr().err and not bad.exists()
    np.savez(tmp_path / "norate.npz", joints=walk_motion(61).joints)
    assert msq_main(["inpaint", f"source={tmp_path / 'norate.npz'}", f"out={bad}",
                     f"checkpoint={bundles[0]}"]) == 1
    assert "stores no frame rate: the model expects 20 fps" in capsys.readouterr().err
    assert not bad.exists()


def test_edit_remask_is_checked_before_loading(tmp_path, capsys):
    out = tmp_path / "e.npz"
    assert msq_main(["edit", f"source={tmp_path / 'x.npz'}", "text=walk faster", "remask=1.5",
                     f"out={out}", f"checkpoint={tmp_path / 'no-bundle'}"]) == 1
    assert "remask=1.5: expected the fraction" in capsys.readouterr().err


def test_edit_cli(bundles, tmp_path, capsys):
    fast = walk_motion(91, fps=30.0).save(tmp_path / "w30.npz")
    out = tmp_path / "e.npz"
    assert msq_main(["edit", f"source={fast}", "text=walk faster", f"out={out}",
                     f"checkpoint={bundles[1]}"]) == 0
    assert "resampling 30 -> 20 fps" in capsys.readouterr().out
    assert Motion.load(out).num_frames == 60
    bad = tmp_path / "bad.npz"
    assert msq_main(["edit", f"source={fast}", "text=walk faster", f"out={bad}",
                     f"checkpoint={bundles[0]}"]) == 1
    assert "editing needs one trained with task 'edit'" in capsys.readouterr().err
    assert not bad.exists()


def test_compose_reharmonise(bundles, walk_file, tmp_path, capsys):
    b = walk_motion(61)
    b.joints[..., 0] *= -1.0  # a mirrored walk (left-right swapped path)
    b_file = b.save(tmp_path / "b.npz")
    out, vid = tmp_path / "r.npz", tmp_path / "r.mp4"
    assert msq_main(["compose", f"a={walk_file}", f"b={b_file}", "mode=temporal", "at=0.5",
                     "reharmonise=true", f"generator={bundles[0]}", "text=a person walks",
                     f"out={out}", f"video={vid}", "steps=2"]) == 0
    assert "seam tokens regenerated" in capsys.readouterr().out
    meta = Motion.load(out).meta["composed"]
    assert meta["reharmonise"] and meta["regenerated_tokens"] > 0
    assert imageio.get_reader(vid).count_frames() == 60
