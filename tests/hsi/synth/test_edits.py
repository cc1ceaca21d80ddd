"""Edit triplets: each edit text changes what it says, measured on the two motions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hsi.synth.edits import (
    EDITS,
    ParamChange,
    applicable,
    apply_edit,
    lie_recipe,
    make_triplet,
    random_triplet,
    sit_recipe,
    walk_recipe,
)
from hsi.synth.parametric_body import BodyShape
from hsi.synth.segments import count_steps, trunk_tilt
from hsi.synth.supports import meta_supports
from hsi.synth.walk import WalkStyle
from scenes.demo import demo_scene

SHAPE = BodyShape.from_height(1.72)
PATH = np.array([[0.0, 0.0], [0.0, 4.0]])


@pytest.fixture(scope="module")
def walk():
    return walk_recipe(PATH, SHAPE, np.random.default_rng(0))


@pytest.fixture(scope="module")
def seat():
    return [s for s in meta_supports(demo_scene("demo:office")) if s.action == "sit"][0]


@pytest.fixture(scope="module")
def bed():
    return [s for s in meta_supports(demo_scene("demo:bedroom")) if s.action == "lie"][0]


def _speed(m) -> float:  # cruising: the middle half of the walk
    p = m.joints[:, 0, :2].astype(float)
    a, b = len(p) // 4, 3 * len(p) // 4
    return float(np.linalg.norm(p[b] - p[a]) / ((b - a) / m.fps))


def _transition_time(m) -> float:
    """Seconds the pelvis height spends between 10 % and 90 % of its range."""
    z = m.joints[:, 0, 2].astype(float)
    lo, hi = z.min(), z.max()
    s = (z - lo) / (hi - lo)
    inside = np.flatnonzero((s > 0.1) & (s < 0.9))
    return (inside[-1] - inside[0]) / m.fps


def test_apply_edit_on_mappings_and_dataclasses():
    style = WalkStyle()
    faster = apply_edit(style, "walk_faster")
    assert isinstance(faster, WalkStyle) and faster.speed == pytest.approx(style.speed * 1.35)
    assert apply_edit({"speed": 1.0}, "walk_faster", strength=0.5)["speed"] == \
        pytest.approx(1.35 ** 0.5)
    with pytest.raises(KeyError, match="left_arm_raise"):
        apply_edit(style, "raise_left_arm")
    assert ParamChange("x", "add", 2.0).apply(1.0, 0.5) == 2.0
    assert ParamChange("x", "set", "knees").apply("thighs") == "knees"
    for edit in EDITS.values():
        assert edit.texts and edit.changes
        if edit.opposite:
            assert EDITS[edit.opposite].opposite == edit.key
            assert EDITS[edit.opposite].action == edit.action


def test_every_edit_has_its_knobs_in_the_synthesis(walk, seat, bed):
    recipes = {"walk": walk, "sit": sit_recipe(seat, SHAPE, np.random.default_rng(1)),
               "stand up": sit_recipe(seat, SHAPE, np.random.default_rng(1), "stand up"),
               "lie": lie_recipe(bed, SHAPE, np.random.default_rng(2))}
    for action, (_, params) in recipes.items():
        wanted = {e.key for e in EDITS.values() if e.action == action}
        assert {e.key for e in applicable(params, action)} == wanted, action


def test_walk_edits_do_what_they_say(walk):
    synthesize, params = walk
    out = {key: make_triplet(synthesize, params, key, seed=3)
           for key in ("walk_faster", "walk_slower", "bigger_steps", "raise_left_arm",
                       "raise_right_arm", "swing_arms_more")}
    src = out["walk_faster"].source
    np.testing.assert_array_equal(src.joints, out["walk_slower"].source.joints)  # same seed
    assert _speed(out["walk_faster"].target) > 1.2 * _speed(src)
    assert _speed(out["walk_slower"].target) < 0.8 * _speed(src)
    big = out["bigger_steps"].target  # same speed, fewer and longer steps
    assert abs(_speed(big) - _speed(src)) < 0.1 * _speed(src)
    assert count_steps(big.joints, big.fps) < count_steps(src.joints, src.fps)
    for key, raised, other in (("raise_left_arm", 20, 21), ("raise_right_arm", 21, 20)):
        j = out[key].target.joints
        assert (j[:, raised, 2] - j[:, other, 2] > 0.4).mean() > 0.95, key
        assert out[key].text in EDITS[key].texts
    swing = lambda m: np.ptp(m.joints[:, 20, :2] - m.joints[:, 0, :2], axis=0).max()  # noqa: E731
    assert swing(out["swing_arms_more"].target) > 1.3 * swing(src)


def test_sit_and_stand_edits(seat):
    rng = np.random.default_rng(4)
    synthesize, params = sit_recipe(seat, SHAPE, rng)
    slow = make_triplet(synthesize, params, "sit_slower", seed=5)
    assert _transition_time(slow.target) > 1.3 * _transition_time(slow.source)
    hunched = make_triplet(synthesize, {**params, "seated_lean": 8.0}, "sit_hunched", seed=5)
    assert trunk_tilt(hunched.target.joints[-5:]).mean() > \
        trunk_tilt(hunched.source.joints[-5:]).mean() + 15.0
    synthesize, params = sit_recipe(seat, SHAPE, rng, "stand up")
    slow = make_triplet(synthesize, params, "stand_slower", seed=6)
    assert _transition_time(slow.target) > 1.3 * _transition_time(slow.source)
    fast = make_triplet(synthesize, params, "stand_faster", seed=6)
    assert len(fast.target) < len(fast.source)


def test_lie_edit_and_random_triplets(bed, walk):
    synthesize, params = lie_recipe(bed, SHAPE, np.random.default_rng(7))
    t = make_triplet(synthesize, params, "lie_slower", seed=8)
    assert len(t.target) > len(t.source) + 10
    assert t.target_params["swing"] == pytest.approx(params["swing"] * 1.5)
    a = random_triplet(*walk, "walk", np.random.default_rng(9))
    b = random_triplet(*walk, "walk", np.random.default_rng(9))
    assert a.edit == b.edit and a.text == b.text
    np.testing.assert_array_equal(a.target.joints, b.target.joints)
    assert dataclasses.is_dataclass(a) and a.text in EDITS[a.edit].texts
