"""A third-party plugin distribution, installed the way pip installs one (a package folder and its
`.dist-info/entry_points.txt` on sys.path), registers one plugin of every kind; `hsi generate`
uses each when it is named, and a broken entry point is warned about once and skipped."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hsi.registry import KINDS
from msq_hsi.paths import CHECKOUT

PLUGIN = '''
"""fakeplug: one plugin of each kind, each leaving a mark where hsi generate's output shows it."""
import numpy as np
from pathlib import Path


def load(source, **options):
    from scenes.demo import demo_scene
    scene = demo_scene("demo:living_room")
    scene.name = "fake:" + source.split(":", 1)[1]
    return scene
load.prefixes = ("fake:",)


def score(motion, points, mask, action, *, scene=None, fps=None, **options):
    from hsi.scoring.scorer import score as base
    out = base(motion, points, mask, action, scene=scene, fps=fps)
    out["fake_score"] = 42.0
    return out


def plan(scene, grounding, *, start_xy=None, fps=20.0, seed=0, **options):
    from hsi.planners import astar
    p = astar(scene, grounding, start_xy=start_xy, fps=fps, seed=seed, **options)
    p.info["planned_by"] = "fakeplug"
    return p


def generate(job):
    """A body standing still at the plan's start, made without any model."""
    from msq.motion import Motion
    from hsi.scoring.body_proxy import tpose_joints
    pose = tpose_joints()
    base = np.asarray(pose, np.float32) - np.asarray(pose, np.float32)[0] * [1, 1, 0]
    base = base + [job.plan.start_xy[0], job.plan.start_xy[1], 0.0]
    return [Motion(np.repeat(base[None], 40, 0), 20.0, meta={"generator": "fake"})
            for _ in range(job.samples)]


class Hook:
    name = "fakehook"
    def __init__(self, **options):
        self.options = options
    def samples(self, num):
        return num * 2
    def frame_hook(self, job):
        return None
    def select(self, candidates, job):
        return [len(candidates) - 1]
    def report(self):
        return {"kept": "last", **self.options}


def export(motion, path, **options):
    path = Path(path)
    path.write_text(f"{motion.num_frames} frames")
    return path
export.suffix = ".fake.txt"
'''
ENTRY_POINTS = """[msq_hsi.plugins]
scene_loader.fake = fakeplug:load
scorer.fake = fakeplug:score
planner.fake = fakeplug:plan
generator.fake = fakeplug:generate
sampler_hook.fake = fakeplug:Hook
exporter.fake = fakeplug:export
planner.broken = fakeplug_missing_module:plan
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    root = tmp_path_factory.mktemp("site")
    (root / "fakeplug.py").write_text(PLUGIN)
    info = root / "fakeplug-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fakeplug\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(ENTRY_POINTS)
    return root


def _hsi(site: Path, *args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(site))
    code = "import sys; from hsi.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=CHECKOUT, env=env,
                          capture_output=True, text=True, timeout=300)


def test_every_kind_is_used_when_named(site, tmp_path):
    assert set(ENTRY_POINTS.split()) >= {f"{k}.fake" for k in KINDS}
    out = tmp_path / "out"
    proc = _hsi(site, "generate", "scene=fake:room", "loader=auto", "text=walk to the bookshelf",
                "start=[2.2,-1.4]", "planner=fake", "generator=fake", "scorer=fake",
                "hooks=[fake]", "hook_options={fake: {tag: 7}}", "exporters=[npz,fake]",
                f"out={out}")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"] == "fake:room"                          # scene_loader, auto dispatch
    assert summary["plan"]["planned_by"] == "fakeplug"               # planner
    assert summary["hooks"]["fakehook"] == {"kept": "last", "tag": 7}   # sampler_hook
    assert len(summary["candidates"]) == 2                           # ... asked for 2 per motion
    assert summary["motions"][0]["scores"]["fake_score"] == 42.0     # scorer
    assert summary["motions"][0]["frames"] == 59   # generator: 40 frames @ 20 fps (1.95 s) -> 30
    assert (out / "motion.fake.txt").read_text() == "59 frames"      # exporter
    assert "broken" not in proc.stderr   # a broken entry point costs nothing until named


def test_a_broken_plugin_is_warned_once_and_the_rest_work(site, tmp_path):
    proc = _hsi(site, "generate", "scene=fake:room", "text=walk to the bookshelf",
                "start=[2.2,-1.4]", "planner=broken", "generator=fake", f"out={tmp_path / 'a'}")
    assert proc.returncode == 1
    assert "planner plugin 'broken' failed to load" in proc.stderr
    assert "fakeplug_missing_module" in proc.stderr
    assert proc.stderr.count("PluginWarning") <= 1
    assert not (tmp_path / "a").exists() or not list((tmp_path / "a").iterdir())
    proc = _hsi(site, "generate", "scene=demo:living_room", "text=walk to the bookshelf",
                "start=[2.2,-1.4]", "generator=fake", f"out={tmp_path / 'b'}")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "b" / "summary.json").is_file()
