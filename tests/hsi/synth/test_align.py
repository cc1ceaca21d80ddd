"""Alignment of motions into scenes: the HUMANISE rule, the checks, supports, real takes."""

from __future__ import annotations

import dataclasses
import math
from collections import Counter

import numpy as np
import pytest
import yaml

from hsi.scoring import body_proxy as body
from hsi.synth import placement as geo
from hsi.synth.align import align_motion, normalise_action, placement_errors, prepare_scene
from hsi.synth.config import AlignConfig
from hsi.synth.parametric_body import BodyShape
from hsi.synth.segments import action_clip, facing, segment_motion
from hsi.synth.sit import synth_sit_down
from hsi.synth.supports import estimate_supports, meta_supports, scene_supports
from hsi.synth.walk import synth_walk
from msq.io import load_bvh
from msq.motion import Motion
from msq_hsi.paths import config_dir
from scenes.demo import demo_scene
from scenes.furniture import KINDS, resolve_params
from scenes.layout import Layout, PlacedObject, Room, build_scene
from scenes.procedural import generate_scene
from scenes.scene import Scene

SHAPE = BodyShape.from_height(1.72)


def _room(*pieces: tuple[str, float, float, float], size: tuple[float, float] = (5.0, 5.0)):
    objects = [PlacedObject(KINDS[k].label, (x, y), yaw, generator=k,
                            params=resolve_params(k, {})) for k, x, y, yaw in pieces]
    return build_scene(Layout(Room(*size, 2.6), objects, name="test room"))


def _moved(m: Motion, yaw: float, shift: tuple[float, float]) -> Motion:
    """The motion somewhere else, so only the alignment can bring it back to the target."""
    t = geo.yaw_transform(yaw, np.array([*shift, 0.0]))
    return m.copy(joints=geo.apply_transform(t, m.joints).astype(np.float32))


@pytest.fixture(scope="module")
def chair_room() -> Scene:
    return _room(("chair", 0.0, 0.8, 180.0))  # faces -y, seat height 0.45 (the default)


def test_config_file_matches_the_dataclass():
    data = yaml.safe_load((config_dir() / "synth" / "align.yaml").read_text())
    assert AlignConfig.load() == AlignConfig(**data)
    assert set(data) == {f.name for f in dataclasses.fields(AlignConfig)}
    with pytest.raises(KeyError, match="unknown"):
        AlignConfig.load({"tries": 3, "bogus": 1})
    assert normalise_action("get_up".replace("_", " ")) == "stand up"


def test_sit_lands_on_the_known_seat(chair_room):
    sup = [s for s in meta_supports(chair_room) if s.action == "sit"][0]
    assert sup.height == pytest.approx(0.45)
    m = _moved(synth_sit_down(sup, SHAPE, np.random.default_rng(0)), 2.0, (3.0, -7.0))
    p = align_motion(m, "sit", chair_room, np.random.default_rng(1))
    assert p is not None and p.target_label == "chair" and p.anchor == len(m) - 1
    pose = p.motion.joints[-1].astype(float)
    hips = pose[[1, 2], 2].mean()
    assert hips == pytest.approx(0.45 + AlignConfig().sit_hip_height, abs=0.02)
    assert sup.contains(pose[0, :2])[0], "the anchor pelvis is over the seat"
    assert np.linalg.norm(pose[0, :2] - sup.centre) < 0.25
    f = facing(pose[None])[0]
    assert math.degrees(math.acos(np.clip(f @ sup.facing, -1, 1))) <= 13.0
    err = placement_errors(p, chair_room)
    assert abs(err["height_error"]) < 0.02 and err["outside"] == 0.0
    assert p.scores["goal_distance"] <= 0.05 and p.scores["non_collision"] >= 0.99
    # the transform maps the input joints onto the placed ones
    np.testing.assert_allclose(geo.apply_transform(p.transform, m.joints), p.motion.joints,
                               atol=1e-4)


def test_stand_up_anchors_the_first_frame(chair_room):
    from hsi.synth.sit import synth_stand_up

    sup = [s for s in meta_supports(chair_room) if s.action == "sit"][0]
    m = _moved(synth_stand_up(sup, SHAPE, np.random.default_rng(2)), -1.0, (-4.0, 2.0))
    p = align_motion(m, "stand up", chair_room, np.random.default_rng(3))
    assert p is not None and p.anchor == 0
    assert sup.contains(p.motion.joints[0, 0, :2])[0]
    assert abs(placement_errors(p, chair_room)["height_error"]) < 0.02


def test_walk_ends_near_and_facing_the_target():
    scene = _room(("table", 0.0, 0.0, 0.0), size=(9.0, 9.0))
    table = next(i.id for i in scene.instances if i.label == "table")
    walk = synth_walk(np.array([[0.0, 0.0], [0.0, 2.5]]), SHAPE, np.random.default_rng(4))
    cfg = AlignConfig()
    for seed in range(3):
        p = align_motion(_moved(walk, seed, (9.0, 9.0)), "walk", scene,
                         np.random.default_rng(seed), target="table")
        assert p is not None and p.target_id == table
        err = placement_errors(p, scene)
        assert cfg.walk_distance[0] - 0.02 <= err["distance"] <= cfg.walk_distance[1] + 0.02
        assert err["facing_error"] <= cfg.walk_yaw_jitter_deg + 8.0


def test_a_placement_through_furniture_is_rejected():
    scene = _room(("wardrobe", 0.0, 0.0, 0.0), size=(6.0, 6.0))
    cfg = AlignConfig()
    ctx = prepare_scene(scene, cfg)
    walk = synth_walk(np.array([[0.0, -2.0], [0.0, 2.0]]), SHAPE, np.random.default_rng(5))
    j = walk.joints.astype(float)  # straight through the wardrobe at the room's centre
    frames = np.arange(0, len(j), 1)
    wardrobe = next(i.id for i in scene.instances if i.label == "wardrobe")
    assert geo_check(j, frames, ctx, wardrobe, cfg) in ("collision", "approach blocked")
    # shifted 1.5 m to the side it passes
    clear = j + np.array([1.8, 0.0, 0.0])
    assert geo_check(clear, frames, ctx, wardrobe, cfg) == ""
    # a room too small for the walk: every try fails, and the reasons say why
    tiny = _room(("cabinet", 0.0, 0.6, 180.0), size=(2.0, 2.0))
    reasons: Counter = Counter()
    assert align_motion(walk, "walk", tiny, np.random.default_rng(6), tries=10,
                        reasons=reasons) is None
    assert sum(reasons.values()) == 10
    assert set(reasons) <= {"outside the room", "approach blocked", "collision"}


def geo_check(j, frames, ctx, target, cfg):
    from hsi.synth.align import _check

    return _check(j, frames, len(j) - 1, ctx, target, None, cfg)


def test_accepted_placements_are_collision_free():
    scene = demo_scene("demo:living_room")
    walk = synth_walk(np.array([[0.0, 0.0], [0.0, 2.0]]), SHAPE, np.random.default_rng(7))
    ctx = prepare_scene(scene)
    placed = [align_motion(walk, "walk", scene, np.random.default_rng(seed)) for seed in range(6)]
    placed = [p for p in placed if p is not None]
    assert len(placed) >= 3
    for p in placed:
        _, _, sd = body.near_pairs(p.motion.joints.astype(float), ctx.xyz, 0.05,
                                   tree=ctx.tree)
        assert (sd <= AlignConfig().max_penetration + 1e-9).all()


def test_supports_by_ray_casting_match_the_layout():
    scene = demo_scene("demo:living_room")
    bare = Scene(scene.mesh, [(i.label, i.faces) for i in scene.instances], name="scan")
    assert meta_supports(bare) is None
    found = scene_supports(bare)
    for sup in meta_supports(scene):
        if sup.label == "stool":  # round: the estimate is the disc's inner square, a bit wider
            continue
        est = [s for s in found if s.instance_id == sup.instance_id and s.action == sup.action]
        assert est, f"no estimate for {sup.label}"
        est = est[0]
        assert est.height == pytest.approx(sup.height, abs=0.01)
        assert np.linalg.norm(est.centre - sup.centre) < 0.03
        assert est.facing @ sup.facing > 0.99, sup.label
        np.testing.assert_allclose(est.half, sup.half, atol=0.03)
    assert estimate_supports(bare, next(i.id for i in bare.instances
                                        if i.label == "bookshelf")) == []


def test_alignment_into_a_scene_without_layout_records():
    scene = demo_scene("demo:office")
    bare = Scene(scene.mesh, [(i.label, i.faces) for i in scene.instances], name="scan")
    sup = [s for s in meta_supports(scene) if s.action == "sit"][0]
    m = synth_sit_down(sup, SHAPE, np.random.default_rng(8))
    p = align_motion(m, "sit", bare, np.random.default_rng(9))
    assert p is not None and p.support.source == "raycast"
    assert abs(placement_errors(p, bare)["height_error"]) < 0.02


# -- real takes ---------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rooms():
    return [generate_scene(s) for s in range(12)]


def _real(cmu_dir, take: str, fps: float, action: str, lead=None) -> Motion:
    m = load_bvh(cmu_dir / f"{take}.bvh", fps=fps).resample(30.0)
    a, b = action_clip(segment_motion(m), action, len(m), lead=lead)
    return m.slice(a, b)


@pytest.mark.parametrize("take,fps,action,lead,labels", [
    ("19_14", 60.0, "sit", 0, None),       # the sit segment (19_14's true rate: 60 fps)
    ("74_12", 60.0, "sit", None, None),    # seated throughout, on a high support
    ("140_09", 120.0, "lie", None, {"bed", "sofa"}),  # the lying segment
])
def test_real_takes_align_into_procedural_rooms(cmu_dir, rooms, take, fps, action, lead,
                                                labels):
    clip = _real(cmu_dir, take, fps, action, lead)
    for k, scene in enumerate(rooms):
        p = align_motion(clip, action, scene, np.random.default_rng(k))
        if p is not None:
            break
    assert p is not None, f"{take} ({action}) aligned into none of {len(rooms)} rooms"
    assert labels is None or p.target_label in labels
    err = placement_errors(p, scene)
    assert abs(err["height_error"]) <= AlignConfig().height_tolerance
    assert err["outside"] == 0.0
    assert p.scores["goal_distance"] <= 0.05


def test_segments_of_the_real_takes(cmu_dir):
    def actions(take, fps):
        return [s.action for s in segment_motion(load_bvh(cmu_dir / f"{take}.bvh", fps=fps))]

    assert actions("19_14", 60.0) == ["walk", "sit", "stand"]
    assert actions("74_12", 60.0) == ["sit"]
    assert actions("140_09", 120.0)[:2] == ["lie", "ground"]
    assert "walk" in actions("131_01", 120.0)
