"""The demo's motion-tasks stage (hsi/demo/tasks.py) on a tiny random bundle saved to disk (the
real h3d263 tokenizer, a 1-layer transformer, a length estimator) and a synthesised
walk-and-sit: every listed file is written, text-to-motion uses the CLI's guidance, the figures
in the summary are those of the saved motions, and a missing bundle skips the stage. A random
transformer makes no quality claim."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from hsi.demo.run import DemoConfig
from hsi.demo.tasks import TasksDemoConfig, markdown_rows, run_tasks_demo
from hsi.render.video_writer import read_video_info
from msq.config import compose
from msq.motion import Motion
from msq.tasks.common import max_frames, text_encoder
from msq.tasks.inpaint import kept_frames
from msq.transformer_io import load_generator, save_generator
from scenes.loaders import load_scene
from tests.msq.tasks_helpers import tiny_generator

START = [2.2, -1.4]
RENDER = {"width": 160, "height": 120, "camera": "threequarter"}
CFG = TasksDemoConfig(video_size=64, video_fps=5.0)


@pytest.fixture(scope="module")
def room():
    return load_scene("demo:living_room")


@pytest.fixture(scope="module")
def stage(tmp_path_factory, room):
    from hsi.synth.parametric_body import BodyShape
    from hsi.synth.sequence import walk_and_sit

    torch.set_num_threads(1)
    text_encoder(None)   # MiniLM once, in setup
    base = tmp_path_factory.mktemp("tasks")
    bundle = save_generator(base / "bundle", tiny_generator(length=True))
    out = base / "out"
    rng = np.random.default_rng(0)
    sofa = room.instances_by_label("sofa")[0].id
    walk_and_sit(room, sofa, BodyShape.sample(rng), rng, start_xy=tuple(START)).save(
        out / "scene_motion.npz")
    summary = run_tasks_demo(str(bundle), CFG, scene_npz=out / "scene_motion.npz", out=out)
    return out, summary, load_generator(bundle)


def test_stage_writes_every_file_it_lists(stage):
    out, s, gen = stage
    assert "skipped" not in s
    listed = s["files"]
    assert listed == sorted([*s["t2m"]["files"],
                             *(f for m in s["inpaint"]["modes"].values() for f in m["files"])])
    assert {"t2m.npz", "t2m.mp4", "inpaint_inbetween.mp4", "inpaint_upper.npz"} <= set(listed)
    for name in listed:
        assert (out / name).stat().st_size > 0, name
    assert not list(out.glob("*.part")) and not list(out.glob(".*part"))
    t2m = Motion.load(out / "t2m.npz")
    assert (t2m.num_frames, t2m.fps, t2m.text) == (s["t2m"]["frames"], 20.0, CFG.text)
    assert 8 <= t2m.num_frames <= max_frames(gen)    # the length estimator's, clipped
    assert t2m.meta["cfg_scale"] == s["t2m"]["cfg_scale"] == 4.0   # msq generate's default
    travel = np.linalg.norm(t2m.joints[-1, 0, :2] - t2m.joints[0, 0, :2])
    assert s["t2m"]["pelvis_travel_m"] == pytest.approx(travel, abs=1e-3)
    skel = read_video_info(out / "t2m.mp4")          # at video_fps: duration kept
    assert skel["frames"] == Motion(t2m.joints, 20.0).resample(CFG.video_fps).num_frames
    json.dumps(s, allow_nan=False)   # the summary is plain JSON (no NaN figures)


def test_inpainting_figures_are_those_of_the_saved_results(stage):
    out, s, gen = stage
    inp = s["inpaint"]
    assert set(inp["modes"]) == set(CFG.inpaint_modes)
    source = Motion.load(out / "scene_motion.npz").resample(20.0)
    source = Motion(source.joints[: max_frames(gen) + 1], 20.0)
    assert inp["frames"] == source.num_frames
    rep = gen.tokenizer.representation
    ref = rep.decode(rep.encode(source.joints))

    def rel(j):   # joints relative to their frame's pelvis, the pelvis keeping its height
        r = j - j[:, :1]
        r[:, 0, 2] = j[:, 0, 2]
        return r

    result = Motion.load(out / "inpaint_inbetween.npz").joints
    assert result.shape == ref.shape
    kept = kept_frames(len(ref), "inbetween")
    err = np.linalg.norm(rel(result)[kept] - rel(ref)[kept], axis=-1).mean() * 1000
    # the kept frames come back as given (float32 files: a few nanometres of rounding)
    assert inp["modes"]["inbetween"]["kept_error_mm"] == pytest.approx(err, rel=1e-4, abs=1e-3)
    assert err < 1e-3 < inp["modes"]["inbetween"]["tokens_kept_error_mm"]
    upper = Motion.load(out / "inpaint_upper.npz").joints
    # upper regenerates torso, arms and head: the pelvis scale is fixed, so the body changes
    assert np.abs(upper - result).max() > 1e-3
    assert inp["modes"]["upper"]["fixed_tokens"][0] > 0
    for mode in CFG.inpaint_modes:
        info = read_video_info(out / f"inpaint_{mode}.mp4")
        assert info["width"] == 2 * CFG.video_size


def test_summary_rows_name_each_task(stage):
    _, s, _ = stage
    rows = dict(markdown_rows(s))
    assert CFG.text in rows["text-to-motion"] and "guidance 4" in rows["text-to-motion"]
    assert {"inpaint inbetween", "inpaint upper", "tasks outputs"} <= set(rows)


def test_missing_bundle_skips_the_stage(tmp_path, room):
    out = tmp_path / "out"
    out.mkdir()
    s = run_tasks_demo(str(tmp_path / "absent"), CFG, scene_npz=out / "scene_motion.npz",
                       out=out)
    assert set(s) == {"skipped"} and str(tmp_path / "absent") in s["skipped"]
    assert list(out.iterdir()) == []
    assert markdown_rows(s) == [("motion tasks", f"skipped: {s['skipped']}")]
    assert "skipped" in run_tasks_demo(None, CFG, scene_npz=out / "x.npz", out=out)


def test_config_keys_compose_and_bad_values_are_named():
    cfg = compose("demo", ["tasks.video_fps=5", "tasks_checkpoint=/x"], DemoConfig)
    assert isinstance(cfg.tasks, TasksDemoConfig) and cfg.tasks.video_fps == 5.0
    assert cfg.tasks_checkpoint == "/x" and cfg.tasks.inpaint_modes == ["inbetween", "upper"]
    with pytest.raises(ValueError, match="tasks.video_fps=100"):
        TasksDemoConfig(video_fps=100.0)
