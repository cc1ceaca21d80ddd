"""Sentences, referring expressions that single out their target, and motion captions."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.synth.language import (
    PHRASES,
    VERBS,
    describe_motion,
    instruction,
    number_word,
    parse_reference,
)
from hsi.synth.parametric_body import BodyShape
from hsi.synth.relations import (
    Reference,
    RelationConfig,
    gap,
    noun_of,
    references,
    resolve,
    scene_objects,
)
from hsi.synth.segments import Segment, count_steps, segment_motion
from hsi.synth.walk import synth_walk
from msq.io import load_bvh
from msq.motion import Motion
from scenes.demo import demo_scene
from scenes.furniture import KINDS, resolve_params
from scenes.layout import Door, Layout, PlacedObject, Room, build_scene
from scenes.procedural import generate_scene


def _room(*pieces, door=None, size=(6.0, 5.0)):
    objects = [PlacedObject(KINDS[k].label, (x, y), yaw, generator=k,
                            params=resolve_params(k, {})) for k, x, y, yaw in pieces]
    return build_scene(Layout(Room(*size, 2.6, 0.1, door), objects, name="test room"))


def _id(scene, label, k=0):
    return [i.id for i in scene.instances if i.label == label][k]


def test_nouns():
    assert noun_of("wooden_table_02") == "wooden table"
    assert noun_of("Office Chair") == "office chair"
    assert noun_of("coffee table") == "coffee table"


def test_relations_on_a_hand_made_room():
    # two chairs: one pulled up to the desk (facing it), one beside the bookshelf facing away
    scene = _room(("desk", -1.5, -2.05, 0.0), ("chair", -1.5, -1.35, 180.0),
                  ("bookshelf", 2.0, 2.3, 180.0), ("chair", 2.0, 1.6, 0.0),
                  ("sofa", -2.5, 1.5, -90.0), door=Door("east", 1.5))
    desk_chair, shelf_chair = _id(scene, "chair", 0), _id(scene, "chair", 1)
    objs = {o.id: o for o in scene_objects(scene)}
    assert gap(objs[desk_chair], objs[_id(scene, "desk")]) < 0.35
    assert resolve(scene, Reference(-1, "chair", "next to", "desk")) == [desk_chair]
    assert resolve(scene, Reference(-1, "chair", "facing", "desk")) == [desk_chair]
    assert resolve(scene, Reference(-1, "chair", "next to", "bookshelf")) == [shelf_chair]
    assert resolve(scene, Reference(-1, "chair", "closest to", "bookshelf")) == [shelf_chair]
    assert resolve(scene, Reference(-1, "chair", "near the door", "door")) == [shelf_chair]
    assert resolve(scene, Reference(-1, "chair", "closest to", "door")) == [shelf_chair]
    assert resolve(scene, Reference(-1, "chair", "farthest from", "door")) == [desk_chair]
    assert resolve(scene, Reference(-1, "chair", "farthest from", "bookshelf")) == [desk_chair]
    # a superlative without a clear winner picks out both, so it is never generated
    wide = RelationConfig(superlative_margin=10.0)
    assert len(resolve(scene, Reference(-1, "chair", "closest to", "door"), wide)) == 2
    assert resolve(scene, Reference(-1, "chair")) == [desk_chair, shelf_chair]
    assert resolve(scene, Reference(-1, "sofa")) == [_id(scene, "sofa")]
    refs = references(scene, desk_chair)
    assert refs and all(resolve(scene, r) == [desk_chair] for r in refs)
    assert {r.relation for r in refs} >= {"next to", "facing"}


def test_the_corner():
    scene = _room(("stool", -2.7, -2.2, 0.0), ("stool", 0.0, 0.0, 0.0))
    corner = _id(scene, "stool", 0)
    assert resolve(scene, Reference(-1, "stool", "in the corner")) == [corner]
    cfg = RelationConfig(corner_gap=0.01)
    assert resolve(scene, Reference(-1, "stool", "in the corner"), cfg) == []


@pytest.fixture(scope="module")
def scenes():
    return [demo_scene(n) for n in ("demo:living_room", "demo:bedroom", "demo:office")] + \
        [generate_scene(s) for s in range(6)]


def test_generated_sentences_resolve_to_exactly_their_target(scenes):
    made = unique = 0
    for k, scene in enumerate(scenes):
        objs = scene_objects(scene)
        nouns = sorted({o.noun for o in objs})
        for obj in objs:
            for action in VERBS:
                rng = np.random.default_rng([k, obj.id, len(action)])
                ins = instruction(scene, action, obj.id, rng)
                made += 1
                if ins is None:  # nothing singles it out: no sentence rather than a wrong one
                    assert references(scene, obj.id) == []
                    continue
                unique += 1
                parsed = parse_reference(ins.text, nouns, obj.id)
                assert parsed is not None, ins.text
                assert parsed.noun == obj.noun and parsed.relation == ins.reference.relation
                assert resolve(scene, parsed) == [obj.id], (scene.name, ins.text)
    assert unique / made > 0.6, f"only {unique} of {made} targets could be referred to"


def test_sentences_are_seeded_and_varied():
    scene = demo_scene("demo:office")
    chair = _id(scene, "chair", 0)
    texts = [instruction(scene, "sit", chair, np.random.default_rng(s)).text for s in range(30)]
    assert texts == [instruction(scene, "sit", chair, np.random.default_rng(s)).text
                     for s in range(30)]
    assert len(set(texts)) >= 5
    assert all("chair" in t and t.split()[0] in ("sit", "take", "have", "go") for t in texts)
    # an ambiguous target only gets a sentence when asked, and it says so
    scene = _room(("stool", -1.0, 0.0, 0.0), ("stool", 1.0, 0.0, 0.0))  # mirror twins
    ambiguous = _id(scene, "stool", 0)
    assert references(scene, ambiguous) == []
    assert instruction(scene, "walk", ambiguous, np.random.default_rng(0)) is None
    ins = instruction(scene, "walk", ambiguous, np.random.default_rng(0), allow_ambiguous=True)
    assert ins is not None and not ins.unique


def test_every_phrase_parses_back():
    nouns = ["chair", "coffee table", "desk"]
    for relation, templates in PHRASES.items():
        for t in templates:
            text = "sit on " + t.format(n="chair", a="coffee table") + "."
            ref = parse_reference(text, nouns)
            assert ref is not None and ref.relation == relation, text
            assert ref.noun == "chair"
            if "{a}" in t:
                assert ref.anchor == "coffee table"


# -- captions -----------------------------------------------------------------------------------
def test_caption_of_a_synthetic_walk():
    rng = np.random.default_rng(0)
    m = synth_walk(np.array([[0.0, 0.0], [0.0, 2.4]]), BodyShape.from_height(1.75), rng)
    steps = count_steps(m.joints, m.fps)
    assert abs(steps - len(m.meta["footsteps"])) <= 1  # the planner's footholds, measured
    text = describe_motion(m)
    assert text.startswith("a person") and "walks" in text and "forward" in text
    assert number_word(steps) in text
    fast = synth_walk(np.array([[0.0, 0.0], [0.0, 6.0]]), BodyShape.from_height(1.75), rng,
                      speed=1.9)
    assert "quickly" in describe_motion(fast)


def test_caption_with_given_segments():
    rng = np.random.default_rng(1)
    m = synth_walk(np.array([[0.0, 0.0], [2.0, 0.0]]), BodyShape.from_height(1.7), rng)
    n = len(m)
    segs = [Segment("walk", 0, n - 20), Segment("stand", n - 20, n)]
    assert describe_motion(m, segs).startswith("a person walks")
    segs = [Segment("walk", 0, n // 2), Segment("sit", n // 2, n, (n - 5, n), "chair")]
    assert describe_motion(m, segs).endswith("and sits down on a chair.")
    assert "on an armchair" in describe_motion(m, [Segment("sit", 0, n, target="armchair")])


def test_captions_of_real_takes(cmu_dir):
    def caption(take, fps, target=None):
        m = load_bvh(cmu_dir / f"{take}.bvh", fps=fps).resample(30.0)
        return describe_motion(m, segment_motion(m), target)

    text = caption("19_14", 60.0, "chair")
    assert "sits down on a chair" in text and text.endswith("stands up.")
    assert caption("74_12", 60.0, "chair") == "a person sits on a chair."
    text = caption("140_09", 120.0)
    assert text.startswith("a person lies on the floor") and "gets up" in text
    assert "walks" in caption("131_01", 120.0)
    assert caption("01_01", 120.0).startswith("a person hops")


def test_walk_pace_ignores_pauses():
    """A standing pause merged into a walk halves its mean speed but not its pace."""
    rng = np.random.default_rng(3)
    m = synth_walk(np.array([[0.0, 0.0], [0.0, 3.0]]), BodyShape.from_height(1.75), rng,
                   speed=1.0)
    j = m.joints
    half = len(j) // 2
    paused = np.concatenate([j[:half], np.repeat(j[half:half + 1], len(j), axis=0), j[half:]])
    v = np.linalg.norm(np.diff(paused[:, 0, :2], axis=0), axis=1) * m.fps
    assert v.mean() < 0.6 < v[v > 0.25].mean()  # the old whole-segment mean read "slowly"
    text = describe_motion(Motion(paused, m.fps), [Segment("walk", 0, len(paused))])
    assert "walks" in text and "slowly" not in text, text


def test_a_reference_at_a_threshold_is_not_written():
    """The synthetic set had "the armchair by the coffee table" with both armchairs 0.35 m from
    it, exactly `next_gap`: the engine read one side of the threshold, the loaded scene's boxes
    the other, and the grounder found no armchair next to the table. A relation is now written
    only when it holds, alone, with every threshold moved 3 cm either way."""
    scene = _room(("desk", -1.5, -2.05, 0.0), ("chair", -1.5, -1.35, 180.0),
                  ("bookshelf", 2.0, 2.3, 180.0), ("chair", 2.0, 1.6, 0.0))
    desk_chair = _id(scene, "chair", 0)
    objs = {o.id: o for o in scene_objects(scene)}
    g = gap(objs[desk_chair], objs[_id(scene, "desk")])
    edge = RelationConfig(next_gap=g)             # the chair sits exactly at the threshold
    assert resolve(scene, Reference(-1, "chair", "next to", "desk"), edge) == [desk_chair]
    assert ("next to", "desk") not in {(r.relation, r.anchor) for r in
                                       references(scene, desk_chair, edge)}
    clear = RelationConfig(next_gap=g + 0.1)
    assert ("next to", "desk") in {(r.relation, r.anchor) for r in
                                   references(scene, desk_chair, clear)}
