"""The demo's motion-tasks stage (hsi/demo/tasks.py) on a tiny random bundle saved to disk (the
real h3d263 tokenizer, a 1-layer transformer, a length estimator), the demo room and a
synthesised walk-and-sit: every listed file is written, the control trajectory is the planner's
free path at the asked speed and height, the figures in the summary are those of the saved
motions, and a missing bundle skips the stage. A random transformer makes no quality claim."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from hsi.demo.run import DemoConfig
from hsi.demo.tasks import TasksDemoConfig, markdown_rows, run_tasks_demo
from hsi.render.video_writer import read_video_info
from hsi.scoring.scorer import score
from msq.config import compose
from msq.motion import Motion
from msq.tasks.common import max_frames, text_encoder
from msq.tasks.inpaint import kept_frames
from msq.transformer_io import load_generator, save_generator
from scenes.approach import approach_pose
from scenes.loaders import load_scene
from scenes.navigation import OccupancyGrid
from tests.msq.tasks_helpers import tiny_generator

START = [2.2, -1.4]
RENDER = {"width": 160, "height": 120, "camera": "threequarter"}
CFG = TasksDemoConfig(video_size=64, video_fps=5.0, points=2048)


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
    summary = run_tasks_demo(str(bundle), CFG, room=room, start_xy=START, target="sofa",
                             scene_npz=out / "scene_motion.npz", out=out, render=RENDER)
    return out, summary, load_generator(bundle)


def test_stage_writes_every_file_it_lists(stage):
    out, s, gen = stage
    assert "skipped" not in s
    listed = s["files"]
    assert listed == sorted([*s["t2m"]["files"], *s["control"]["files"],
                             *(f for m in s["inpaint"]["modes"].values() for f in m["files"])])
    assert {"t2m.npz", "t2m.mp4", "control.npz", "control.mp4", "control_trajectory.npy",
            "inpaint_inbetween.mp4", "inpaint_upper.npz"} <= set(listed)
    for name in listed:
        assert (out / name).stat().st_size > 0, name
    assert not list(out.glob("*.part")) and not list(out.glob(".*part"))
    t2m = Motion.load(out / "t2m.npz")
    assert (t2m.num_frames, t2m.fps, t2m.text) == (s["t2m"]["frames"], 20.0, CFG.text)
    assert 8 <= t2m.num_frames <= max_frames(gen)    # the length estimator's, clipped
    info = read_video_info(out / "control.mp4")      # the in-room render, one frame per frame
    assert (info["frames"], info["width"], info["height"]) == (s["control"]["frames"], 160, 120)
    skel = read_video_info(out / "t2m.mp4")          # at video_fps: duration kept
    assert skel["frames"] == Motion(t2m.joints, 20.0).resample(CFG.video_fps).num_frames
    json.dumps(s, allow_nan=False)   # the summary is plain JSON (no NaN figures)


def test_control_trajectory_is_the_planners_free_path(stage, room):
    out, s, gen = stage
    traj = np.load(out / "control_trajectory.npy").astype(np.float64)
    c = s["control"]
    assert traj.shape == (c["trajectory_frames"], 3) and len(traj) >= 20
    grid = OccupancyGrid.from_scene(room)
    assert grid.is_free(traj[:, :2]).all()
    for a, b in zip(traj[:-1, :2], traj[1:, :2], strict=True):   # and every step between them
        assert grid.segment_free(a, b[None])[0]
    np.testing.assert_allclose(traj[0, :2], START, atol=1e-6)
    if c["planned_frames"] == c["trajectory_frames"]:   # not cut to the model's window
        goal, _ = approach_pose(room, room.instances_by_label("sofa")[0].id, "sit", grid,
                                start_xy=np.array(START))
        np.testing.assert_allclose(traj[-1, :2], goal, atol=1e-6)
    step = np.linalg.norm(np.diff(traj[:, :2], axis=0), axis=1) * 20.0   # m/s at 20 fps
    assert np.all(step <= CFG.speed + 1e-6) and np.all(step > 0.9 * CFG.speed)
    np.testing.assert_allclose(traj[:, 2], CFG.pelvis_height, atol=1e-6)


def test_control_motion_is_in_the_room_frame_with_the_reported_error(stage, room):
    out, s, gen = stage
    c = s["control"]
    traj = np.load(out / "control_trajectory.npy").astype(np.float64)
    motion = Motion.load(out / "control.npz")
    assert motion.num_frames == c["frames"] >= len(traj) and motion.fps == 20.0
    # h3d263 motions start at their origin: put back in the asked frame, at the path's start
    np.testing.assert_allclose(motion.joints[0, 0, :2], traj[0, :2], atol=1e-4)
    err = np.linalg.norm(motion.joints[: len(traj), 0] - traj, axis=1) * 100.0
    assert c["pelvis_error_cm"] == pytest.approx(err.mean(), abs=1e-3)
    assert c["pelvis_error_max_cm"] == pytest.approx(err.max(), abs=1e-3)
    # the scores are of this motion against this room
    figures = score(motion, room.points(CFG.points, seed=CFG.seed), None, "walk", scene=room)
    for key, value in c["scores"].items():
        assert value == pytest.approx(figures[key], abs=1e-6), key
    assert "goal_distance" not in c["scores"]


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
    assert inp["modes"]["inbetween"]["kept_error_mm"] == pytest.approx(err, rel=1e-4)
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
    assert f"mean {s['control']['pelvis_error_cm']:.1f} cm" in rows["control pelvis error"]
    assert CFG.text in rows["text-to-motion"]
    assert {"inpaint inbetween", "inpaint upper", "tasks outputs"} <= set(rows)


def test_missing_bundle_skips_the_stage(tmp_path, room):
    out = tmp_path / "out"
    out.mkdir()
    s = run_tasks_demo(str(tmp_path / "absent"), CFG, room=room, start_xy=START,
                       target="sofa", scene_npz=out / "scene_motion.npz", out=out,
                       render=RENDER)
    assert set(s) == {"skipped"} and str(tmp_path / "absent") in s["skipped"]
    assert list(out.iterdir()) == []
    assert markdown_rows(s) == [("motion tasks", f"skipped: {s['skipped']}")]
    assert "skipped" in run_tasks_demo(None, CFG, room=room, start_xy=START, target="sofa",
                                       scene_npz=out / "x.npz", out=out, render=RENDER)


def test_config_keys_compose_and_bad_values_are_named():
    cfg = compose("demo", ["tasks.speed=1.3", "tasks_checkpoint=/x"], DemoConfig)
    assert isinstance(cfg.tasks, TasksDemoConfig) and cfg.tasks.speed == 1.3
    assert cfg.tasks_checkpoint == "/x" and cfg.tasks.inpaint_modes == ["inbetween", "upper"]
    with pytest.raises(ValueError, match="tasks.speed=11"):
        TasksDemoConfig(speed=11.0)
    with pytest.raises(ValueError, match="tasks.control_goal"):
        TasksDemoConfig(control_goal=[1.0])
