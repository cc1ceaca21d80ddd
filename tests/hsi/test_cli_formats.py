"""Real-world inputs to `hsi render` and `hsi score` (and `msq info`): every motion format the
msq verbs read (Motion NPZ, BVH, HumanML3D `.npy` joints (T, 22, 3) and features (T, 263)),
from folders and to files whose paths hold spaces, parentheses and a colon; and Ctrl-C during a
render: one line, exit 130, nothing half-written."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hsi.cli import main as hsi_main
from hsi.render.video_writer import read_video_info
from msq.axes import zup_to_yup
from msq.cli import main as msq_main
from msq.motion import Motion
from msq.representation import get_representation
from msq_hsi.paths import CHECKOUT
from tests.msq.tasks_helpers import walk_motion

FRAMES = 30  # the walk: 30 frames at 20 fps (HumanML3D's rate, what .npy files are read at)


@pytest.fixture(scope="module")
def motions(tmp_path_factory) -> dict[str, tuple[Path, int]]:
    """format -> (file in a folder with spaces and parentheses, frames it holds)."""
    d = tmp_path_factory.mktemp("my motions (v2)") / "take 1: walk"
    d.mkdir()
    walk = walk_motion(FRAMES)
    np.save(d / "new joints (T, 22, 3).npy", zup_to_yup(walk.joints))
    feats = get_representation("h3d263", fps=20.0).encode(walk.joints)
    np.save(d / "joint vecs (T, 263).npy", feats)
    return {"npz": (walk.save(d / "walk (a).npz"), FRAMES),
            "npy joints": (d / "new joints (T, 22, 3).npy", FRAMES),
            "npy features": (d / "joint vecs (T, 263).npy", len(feats))}


@pytest.fixture(scope="module")
def bvh(cmu_dir, tmp_path_factory) -> Path:
    """A real CMU take (skipped without ../shared/data/cmu), copied under a path with spaces."""
    folder = tmp_path_factory.mktemp("cmu take (real)")
    target = folder / "131_01 walk.bvh"
    target.write_bytes((cmu_dir / "131_01.bvh").read_bytes())
    return target


@pytest.mark.parametrize("kind", ["npz", "npy joints", "npy features"])
def test_render_and_score_read_every_format(kind, motions, tmp_path, capsys) -> None:
    path, frames = motions[kind]
    out = tmp_path / "out dir (1)" / "render: walk (1).mp4"
    assert hsi_main(["render", f"motion={path}", "scene=demo:living_room", f"out={out}",
                     "width=64", "height=48", "camera=topdown"]) == 0, capsys.readouterr().err
    info = read_video_info(out)
    assert info["frames"] == frames and info["fps"] == pytest.approx(20.0)
    report = tmp_path / "out dir (1)" / "scores (1).json"
    assert hsi_main(["score", f"motion={path}", "scene=demo:living_room", "target=sofa",
                     "action=walk to the sofa", f"json={report}"]) == 0
    printed = capsys.readouterr().out
    assert f"motion {path} ({frames} frames @ 20 fps)" in printed
    figures = json.loads(report.read_text())["figures"]
    assert all(np.isfinite(v) for v in figures.values())
    assert sorted(p.name for p in report.parent.iterdir()) == sorted([out.name, report.name])
    assert msq_main(["info", f"input={path}"]) == 0
    assert f"Motion(frames={frames}, fps=20" in capsys.readouterr().out


def test_npy_joints_score_as_the_same_motion(motions, tmp_path, capsys) -> None:
    """A HumanML3D joints file (y-up) and the Motion NPZ it was made from are one motion."""
    scores = []
    for kind in ("npz", "npy joints"):
        report = tmp_path / f"{kind}.json"
        assert hsi_main(["score", f"motion={motions[kind][0]}", "scene=demo:living_room",
                         "target=sofa", f"json={report}"]) == 0
        scores.append(json.loads(report.read_text())["figures"])
    assert scores[0] == pytest.approx(scores[1], abs=1e-6)


def test_render_and_score_a_real_bvh(bvh, tmp_path, capsys) -> None:
    motion = Motion.load(_converted(bvh, tmp_path))
    out = tmp_path / "bvh out (2)" / "take.mp4"
    assert hsi_main(["render", f"motion={bvh}", "scene=demo:living_room", f"out={out}",
                     "width=64", "height=48", "camera=topdown", "fps=10"]) == 0
    assert read_video_info(out)["frames"] == len(motion.resample(10.0))
    report = tmp_path / "bvh out (2)" / "take (scores).json"
    assert hsi_main(["score", f"motion={bvh}", "scene=demo:living_room",
                     f"json={report}"]) == 0
    assert f"({len(motion)} frames @ {motion.fps:g} fps)" in capsys.readouterr().out
    assert np.isfinite(json.loads(report.read_text())["figures"]["foot_skating"])


def _converted(bvh: Path, tmp_path: Path) -> Path:
    """`msq convert` between paths with spaces, parentheses and a colon, and back."""
    npz = tmp_path / "converted (x): one" / "walk (120 fps).npz"
    assert msq_main(["convert", f"input={bvh}", f"output={npz}", "text=a person walks"]) == 0
    again = tmp_path / "converted (x): one" / "again (bvh).bvh"
    assert msq_main(["convert", f"input={npz}", f"output={again}"]) == 0
    assert Motion.load(npz).num_frames == len(Motion.load(npz))
    assert msq_main(["convert", f"input={again}", f"output={npz}"]) == 0
    return npz


def test_convert_between_paths_with_spaces_and_parentheses(motions, tmp_path, capsys) -> None:
    src = motions["npz"][0]
    out = tmp_path / "out (final): v1" / "walk at 30 (fps).npz"
    assert msq_main(["convert", f"input={src}", f"output={out}", "resample=30",
                     "text=walk, then stop (twice)"]) == 0
    assert f"{src} -> {out}: " in capsys.readouterr().out
    motion = Motion.load(out)
    assert motion.fps == 30.0 and motion.text == "walk, then stop (twice)"
    bvh = out.with_name("walk (bvh).bvh")
    assert msq_main(["convert", f"input={out}", f"output={bvh}"]) == 0
    assert msq_main(["convert", f"input={motions['npy features'][0]}",
                     f"output={out.with_name('from features (263).npz')}"]) == 0
    assert sorted(p.name for p in out.parent.iterdir()) == sorted(
        [out.name, bvh.name, "from features (263).npz"])


def test_ctrl_c_during_a_render_leaves_nothing(tmp_path) -> None:
    """A real SIGINT to `hsi render` while frames are drawn: exit 130, the one-line message,
    no traceback, no video and no temporary file."""
    src = walk_motion(600, fps=30.0).save(tmp_path / "long walk (1).npz")
    out = tmp_path / "out (render)"
    cmd = [sys.executable, "-c", "import sys; from hsi.cli import main; sys.exit(main())",
           "render", f"motion={src}", "scene=demo:living_room", f"out={out / 'r.mp4'}",
           f"sheet={out / 's.png'}", "width=64", "height=48"]
    # a shell's background job starts with SIGINT ignored, which Python would keep: restore it
    proc = subprocess.Popen(cmd, cwd=CHECKOUT, stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                            env=dict(os.environ, OMP_NUM_THREADS="1"),
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen = b""
    try:
        deadline = time.monotonic() + 120
        while b"frame/s" not in seen:  # the progress bar is moving: frames are being drawn
            assert time.monotonic() < deadline and proc.poll() is None, seen.decode()
            seen += proc.stderr.read1(256)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    err = (seen + err).decode()
    assert proc.returncode == 130, err
    assert "hsi render: interrupted (nothing half-written is left" in err
    assert "Traceback" not in err
    assert not out.exists() or sorted(p.name for p in out.iterdir()) == []
