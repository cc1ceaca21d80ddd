"""hsi.grounding: sentences to (action, instance) in the demo rooms, the data engine's own
referring expressions read back, and the errors a user meets."""

from __future__ import annotations

import numpy as np
import pytest

from hsi.grounding import GroundingError, action_of, ground
from hsi.synth.language import instruction
from hsi.synth.relations import scene_objects
from scenes.demo import demo_scene


@pytest.fixture(scope="module")
def rooms():
    return {n: demo_scene(f"demo:{n}") for n in ("living_room", "bedroom", "office")}


@pytest.mark.parametrize("room, text, action, target", [
    ("living_room", "sit on the sofa", "sit", 2),
    ("living_room", "Please sit on the couch.", "sit", 2),          # a synonym of the class
    ("living_room", "sit on the armchair closest to the door", "sit", 5),
    ("living_room", "take a seat on the chair farthest from the bookshelf", "sit", 8),
    ("living_room", "lie down on the sofa", "lie", 2),
    ("living_room", "walk to the bookshelf", "walk", 11),
    ("living_room", "get up from the stool and walk away", "stand up", 13),
    ("bedroom", "stand up from sitting on the chair", "stand up", 7),   # not a sit
    ("bedroom", "walk over to the bed and lie down", "lie", 2),
    ("office", "sit on the armchair", "sit", 10),
])
def test_sentences_ground_to_their_instance(rooms, room, text, action, target):
    g = ground(rooms[room], text)
    assert (g.action, g.target_id) == (action, target), g
    assert g.target_label == rooms[room].instance(target).label
    assert g.motion_text.startswith("a person ") and g.why


def test_the_data_engines_instructions_read_back_to_their_target(rooms):
    """Every referable object of the three rooms, worded by the data engine's HUMANISE-style
    generator with several seeds: the grounding must pick exactly the instance it was made for
    (relations such as "the chair facing the stool" included)."""
    checked = 0
    for scene in rooms.values():
        for obj in scene_objects(scene):
            for seed in range(3):
                said = instruction(scene, "walk", obj.id, np.random.default_rng(seed))
                if said is None:   # nothing singles the object out in words
                    continue
                g = ground(scene, said.text)
                assert g.target_id == obj.id, (said.text, g)
                assert g.action == "walk"
                checked += 1
    assert checked >= 40


def test_actions_and_free_text():
    assert action_of("go and sit on the sofa") == "sit"
    assert action_of("lay down on the bed") == "lie"
    assert action_of("rise from the chair") == "stand up"
    assert action_of("wave both hands") is None


def test_free_text_is_generated_from_the_text(rooms):
    g = ground(rooms["living_room"], "a person waves both hands")
    assert (g.action, g.target_id, g.motion_text) == ("free", None, "a person waves both hands")
    g = ground(rooms["living_room"], "a person walks in a circle")
    assert g.action == "free"


def test_bad_sentences_say_what_is_wrong(rooms):
    room = rooms["living_room"]
    with pytest.raises(GroundingError, match="names no object.*armchair, bookshelf"):
        ground(room, "go to the fridge")
    with pytest.raises(GroundingError, match=r"matches 4 objects: 7 \(chair: say \"the chair"):
        ground(room, "sit on the chair")
    with pytest.raises(GroundingError, match=r"no surface to lie on; objects to lie on here: "
                                             r"sofa \(2\)"):
        ground(room, "lie on the stool")
    with pytest.raises(GroundingError, match="empty"):
        ground(room, "   ")
    with pytest.raises(GroundingError, match="target=99: no such object"):
        ground(room, "sit here", target=99)
    assert ground(room, "sit here", target=4).target_id == 4


def test_a_relation_that_does_not_hold_is_noted_for_a_unique_noun(rooms):
    g = ground(rooms["living_room"], "sit on the sofa next to the bookshelf")
    assert g.target_id == 2 and "does not hold" in g.why
