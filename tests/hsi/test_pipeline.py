"""hsi.pipeline with the shipped text-to-motion bundle (checkpoints/msq-t2m, part of the
repository): a sentence in a demo room gives motion in that room that follows the plan and is
scored there; the hooks do what they say; outputs are complete; bad settings fail early."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hsi.hooks import Rerank, colliding_frames
from hsi.pipeline import PipelineConfig, PipelineError, run
from hsi.registry import PluginError
from scenes.demo import demo_scene


@pytest.fixture(scope="module")
def room():
    return demo_scene("demo:living_room")


@pytest.fixture(scope="module")
def sit(room):
    return run(PipelineConfig(scene="demo:living_room", text="sit on the sofa",
                              start=[2.2, -1.4], seed=0), scene=room)


def test_sit_on_the_sofa_follows_the_plan_in_the_room(sit):
    r = sit
    assert (r.grounding.action, r.grounding.target_id) == ("sit", 2)
    m = r.motions[0]
    assert m.fps == 30.0 and m.text == "sit on the sofa"
    assert m.duration == pytest.approx(r.plan.frames / r.plan.fps, abs=0.1)
    # root=trajectory: the pelvis is where the plan puts it on the floor, at every frame
    plan_xy = r.plan.pelvis[:, :2]
    t_plan = np.arange(len(plan_xy)) / r.plan.fps
    t = np.arange(m.num_frames) / m.fps
    want = np.stack([np.interp(t, t_plan, plan_xy[:, d]) for d in (0, 1)], axis=1)
    assert np.linalg.norm(m.joints[:, 0, :2] - want, axis=1).max() < 0.02
    s = r.scores[0]
    assert set(s) >= {"goal_distance", "contact", "non_collision", "foot_skating"}
    assert s["goal_distance"] < 0.2 and s["non_collision"] > 0.99      # measured 0.000, 0.9999
    assert set(r.timings) >= {"load scene", "ground", "plan", "crop", "generate", "score"}


def test_crop_is_afford_motions_around_the_plan(sit):
    crop = sit.crop
    assert len(crop.points) == 8192 and crop.size == 4.0
    back = crop.points.xyz @ np.linalg.inv(crop.matrix)[:3, :3].T + \
        np.linalg.inv(crop.matrix)[:3, 3]
    centre = (sit.plan.pelvis[:, :2].min(0) + sit.plan.pelvis[:, :2].max(0)) / 2
    assert np.abs(back[:, :2] - centre).max() <= 2.0 + 1e-4


def test_rerank_keeps_the_candidate_of_lowest_cost(room):
    r = run(PipelineConfig(scene="demo:living_room", text="walk to the bookshelf",
                           start=[2.2, -1.4], seed=1, hooks=["rerank"],
                           hook_options={"rerank": {"n": 4}}), scene=room)
    rep = r.hooks["rerank"]
    assert rep["candidates"] == 4 and len(r.candidates) == 4 and len(r.motions) == 1
    hook = Rerank()
    costs = [hook.cost(c.scores) for c in r.candidates]
    assert rep["costs"] == pytest.approx(costs, abs=1e-4)
    assert rep["chosen"] == [int(np.argmin(costs))]
    assert r.scores[0] == r.candidates[rep["chosen"][0]].scores
    assert rep["chosen_cost"][0] <= rep["first_cost"] + 1e-9


def test_resample_redraws_colliding_frames(room):
    """With max_inside=0 any scene point inside the body flags its frame: the hook is asked
    after the first draw, flags at least the colliding frames (grown by its margin), and its
    final count is that of the returned motion."""
    r = run(PipelineConfig(scene="demo:living_room", text="walk to the bookshelf",
                           start=[2.2, -1.4], seed=2, hooks=["resample"],
                           hook_options={"resample": {"max_inside": 0}}), scene=room)
    rep = r.hooks["resample"]
    assert rep["rounds"], rep
    first = rep["rounds"][0]
    assert first["redrawn_frames"][0] >= first["colliding_frames"][0]
    xyz = np.asarray(room.points(8192, seed=2).xyz)
    final = colliding_frames(r.candidates[0].motion.joints, xyz, 0).sum()
    assert rep["colliding_frames_final"] == [int(final)]


def test_footclean_pins_feet_on_the_scene_floor_before_scoring(room):
    """The hook's finish step runs before scoring: the returned motion carries its cleanup
    report, its skating ratio falls, hips and everything above them are untouched, and the
    scores are those of the cleaned motion."""
    from hsi.hooks import HookError
    from hsi.scoring.scorer import score

    kw = dict(scene="demo:living_room", text="walk to the bookshelf", start=[2.2, -1.4], seed=1)
    plain = run(PipelineConfig(**kw), scene=room)
    r = run(PipelineConfig(**kw, hooks=["footclean"]), scene=room)
    rep = r.hooks["footclean"]["motions"][0]
    meta = r.motions[0].meta["foot_cleanup"]
    assert rep["pins"] > 0 and rep["skating_ratio"][1] < rep["skating_ratio"][0]
    assert meta["skating_after"]["ratio"] == pytest.approx(rep["skating_ratio"][1], abs=1e-4)
    before, after = plain.motions[0].joints, r.motions[0].joints
    legs = [4, 5, 7, 8, 10, 11]
    still = [j for j in range(22) if j not in legs]
    np.testing.assert_allclose(after[:, still], before[:, still], atol=1e-5)
    assert np.abs(after[:, legs] - before[:, legs]).max() > 0.01
    points = room.points(8192, seed=1)
    mask = points.instance == r.grounding.target_id
    again = score(r.motions[0], points, mask, "walk", scene=room)
    assert again["foot_skating"] == pytest.approx(r.scores[0]["foot_skating"], rel=1e-6)
    with pytest.raises(HookError, match="lock_root=true would move"):
        run(PipelineConfig(**kw, hooks=["footclean"],
                           hook_options={"footclean": {"lock_root": True}}), scene=room)


def test_free_text_is_placed_at_the_start(room):
    r = run(PipelineConfig(scene="demo:living_room", text="a person waves both hands",
                           start=[2.2, -1.4], seed=0), scene=room)
    m = r.motions[0]
    assert r.grounding.action == "free" and np.isnan(r.scores[0]["goal_distance"])
    np.testing.assert_allclose(m.joints[0, 0, :2], [2.2, -1.4], atol=1e-4)
    assert m.joints[:, :, 2].min() > -0.05


def test_save_writes_every_listed_file(sit, tmp_path):
    record = sit.save(tmp_path / "out")
    files = sorted(p.name for p in (tmp_path / "out").iterdir())
    assert files == record["files"]
    assert {"motion.npz", "motion.bvh", "motion.glb", "scores.json", "summary.md"} <= set(files)
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["understood"]["target_id"] == 2 and summary["plan"]["phases"]
    assert "the only sofa" in (tmp_path / "out" / "summary.md").read_text()


def test_bad_settings_fail_before_work(room):
    with pytest.raises(PluginError, match="unknown generator plugin 'diffusion'; available: "
                                          "control"):
        run(PipelineConfig(generator="diffusion"), scene=room)
    with pytest.raises(PluginError, match="unknown sampler_hook plugin 'rerrank'; available: "
                                          "footclean, rerank, resample"):
        run(PipelineConfig(hooks=["rerrank"]), scene=room)
    with pytest.raises(PipelineError, match="text= is empty"):
        PipelineConfig(text=" ")
    with pytest.raises(PipelineError, match="affordance='learned'"):
        PipelineConfig(affordance="learned")
