"""The quick-start demo: the scene stage through the pipeline, the data engine's reference, and the
mocap pipeline (real take)."""

import json

import numpy as np
import pytest

from hsi.demo.run import DemoConfig, run_demo
from hsi.render.video_writer import read_video_info
from msq.motion import Motion


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    cfg = DemoConfig(out=str(out), plot_frames=4, width=160, height=120)
    return out, run_demo(cfg)


def test_scene_stage_is_the_pipeline(demo):
    out, summary = demo
    sc = summary["scene"]
    assert sc["understood"]["action"] == "sit" and sc["target"]["label"] == "sofa"
    assert sc["plan"]["start_xy"] == [2.2, -1.4] and sc["generator"] == "control"
    f = sc["scores"]
    # the generated body ends on the sofa and does not go through the room (measured with the
    # shipped bundle: goal distance 0.000 m, non-collision 0.9999)
    assert f["goal_distance"] < 0.2 and f["non_collision"] > 0.99
    info = read_video_info(out / "scene.mp4")
    assert (info["frames"], info["width"], info["height"]) == (sc["frames"], 160, 120)
    motion = Motion.load(out / "scene_motion.npz")
    assert motion.num_frames == sc["frames"] and motion.text == "sit on the sofa"
    np.testing.assert_allclose(motion.joints[0, 0, :2], [2.2, -1.4], atol=1e-3)
    scores = json.loads((out / "scene_motion.scores.json").read_text())
    assert scores["goal_distance"] == pytest.approx(f["goal_distance"])
    for name in ("scene_sheet.png", "scene_motion.bvh", "scene_motion.glb"):
        assert (out / name).stat().st_size > 0


def test_stage_two_runs_beside_it(demo):
    """`also: [scene]`: the same request through stage 2 (checkpoints/msq-hsi), scored and
    exported next to the main motion, and said in summary.md."""
    out, summary = demo
    a = summary["scene"]["also"]["scene"]
    motion = Motion.load(out / "scene_motion_scene.npz")
    assert motion.num_frames == a["frames"] and motion.meta["generator"] == "scene"
    np.testing.assert_allclose(motion.joints[0, 0, :2], [2.2, -1.4], atol=0.05)   # its start
    scores = json.loads((out / "scene_motion_scene.scores.json").read_text())
    assert scores["goal_distance"] == pytest.approx(a["scores"]["goal_distance"])
    assert "scene_motion_scene.glb" in summary["scene"]["files"]
    assert "| scores (scene) | goal distance" in (out / "summary.md").read_text()


def test_data_engine_reference(demo):
    out, summary = demo
    e = summary["engine"]
    assert "sofa" in e["text"] and e["quality_passed"], e["quality_failures"]
    f = e["scores"]
    # the synthesised body ends seated on the sofa: touching it, in contact, inside nothing
    assert f["goal_distance"] < 0.05 and f["non_collision"] > 0.995 and f["contact"] > 0.5
    assert f["floor_penetration_max"] < 0.02 and f["foot_skating"] < 0.05
    assert Motion.load(out / "engine_motion.npz").num_frames == e["frames"]


def test_mocap_pipeline(cmu_dir, demo):
    out, summary = demo
    s = summary["mocap"]
    for name in ("motion.npz", "motion.bvh", "h3d263.npy", "skeleton.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    assert not list(out.glob(".*part")), "temporary files left behind"
    assert json.loads((out / "summary.json").read_text()) == json.loads(json.dumps(summary))
    motion = Motion.load(out / "motion.npz")
    assert motion.num_frames == s["frames"] and motion.fps == 120.0
    # CMU subject 131 measures 1.45 m by the head-joint proxy (see tests/msq/io/test_bvh.py)
    assert 1.40 < s["standing_height_m"] < 1.95
    assert s["h3d263"]["dim"] == 263 and s["h3d263"]["mean_mm"] < 1.0
    assert s["joints66"]["max_mm"] == 0.0
    assert s["bvh_roundtrip"]["mean_mm"] < 10.0
    assert np.load(out / "h3d263.npy").shape == (s["h3d263"]["frames"], 263)
    import matplotlib.image

    png = matplotlib.image.imread(out / "skeleton.png")
    assert png.shape[0] > 100 and png.shape[1] > 4 * 100
    assert (png[..., :3].mean(-1) < 0.5).mean() > 0.001  # skeleton lines, not a blank plot


def test_demo_rejects_missing_take(tmp_path):
    with pytest.raises(FileNotFoundError):
        run_demo(DemoConfig(take=str(tmp_path / "nope.bvh"), out=str(tmp_path / "o"),
                            width=160, height=120))
