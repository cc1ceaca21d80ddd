"""Ground an instruction in a scene: which action, on which instance, and why.

    ground(scene, "sit on the sofa next to the table")
    -> Grounding(action="sit", target_id=2, target_label="sofa",
                 reference="the sofa next to the table", why="...", motion_text="...")

Action: the first family whose words appear, in the order stand up ("stand up", "get up",
"rise"), lie ("lie", "lay", "lying"), sit ("sit", "take a seat"), walk ("walk", "go", "head",
"approach", "move", "come"): "stand up from sitting on the chair" is a stand-up, "walk to the bed
and lie down" a lie. A sentence that names an object but no action walks to it; one that names
no object and no action is "free" text, generated from the text alone.

Target: the data engine's own referring expressions, read back. Every object of the scene
(`hsi.synth.relations.scene_objects`) can be named by its noun ("wooden table") or, when the
sentence uses another word for its class, by that word ("couch" for a sofa, "seat" for a chair:
`scenes.labels.nyu40_id` decides the class). `hsi.synth.language.parse_reference` finds the
longest referring expression among those words ("the chair next to the desk") and
`hsi.synth.relations.resolve` lists the instances it picks out. Exactly one: grounded. More than
one: `GroundingError` listing each with its id and a reference that singles it out. None: an
error listing the labels present. The target must afford the action: a chair has nothing to lie
on (`hsi.synth.supports.scene_supports`), and the error lists what does.

`motion_text` is the sentence the text-to-motion model is given, in the vocabulary of its
captions ("a person walks forward and sits down on a sofa."); free text passes as it is.
"""

from __future__ import annotations

import re
from dataclasses import replace
from typing import TYPE_CHECKING

from hsi.plugin_types import Grounding
from hsi.synth.language import PHRASES, parse_reference
from hsi.synth.relations import Reference, noun_of, references, resolve, scene_objects
from scenes.labels import NYU40_ID, NYU40_NAMES, nyu40_id

if TYPE_CHECKING:
    from scenes.scene import Scene

# action families in priority order (module docstring)
ACTION_WORDS: tuple[tuple[str, str], ...] = (
    ("stand up", r"\b(stand(s|ing)?\s+up|get(s|ting)?\s+up|rise|rises|rising|get\s+off)\b"),
    ("lie", r"\b(lie|lies|lying|lay|lays|laying)\b"),
    ("sit", r"\b(sit|sits|sitting|sat|seat\s+yourself|take\s+a\s+seat|have\s+a\s+seat)\b"),
    ("walk", r"\b(walk|walks|walking|go|goes|going|head|heads|approach|approaches|move|moves|"
             r"come|comes|step|steps|stroll|strolls|run|runs)\b"),
)
# words a sentence may use for a class that differ from the NYU40 name and its aliases
CLASS_WORDS: dict[str, str] = {"seat": "chair", "settee": "sofa", "loveseat": "sofa",
                               "bedside table": "night stand", "nightstand": "night stand"}
# the model's caption vocabulary (hsi.synth.language.describe_motion)
MOTION_TEXT: dict[str, str] = {
    "walk": "a person walks forward.",
    "sit": "a person walks forward and sits down on {noun}.",
    "lie": "a person walks forward and lies down on {noun}.",
    "stand up": "a person stands up from {noun} and walks forward.",
}
SUPPORT_OF = {"sit": "sit", "lie": "lie", "stand up": "sit"}
# words that never start or end a furniture noun ("the stool and ..." names a stool, not "stool
# and")
_FUNCTION_WORDS = frozenset({
    "a", "an", "the", "and", "or", "to", "on", "of", "from", "in", "at", "by", "with", "next",
    "near", "onto", "into", "up", "down", "off", "over", "then", "it", "its"})


class GroundingError(ValueError):
    """An instruction that names nothing in the scene, names it ambiguously, or asks for an
    action the named object does not afford."""


def action_of(text: str) -> str | None:
    """The action family the sentence asks for (module docstring), None if it names none."""
    low = text.lower()
    for action, pattern in ACTION_WORDS:
        if re.search(pattern, low):
            return action
    return None


def _class_word(word: str) -> int | None:
    """The NYU40 id a free word names, None for words that name no furniture class."""
    word = CLASS_WORDS.get(word, word)
    cid = nyu40_id(word)
    named = word in NYU40_NAMES or cid != NYU40_ID["otherfurniture"]
    return cid if named else None


def _vocabulary(scene: Scene, text: str) -> tuple[list, dict[str, set[int]]]:
    """The scene's objects and, for every word the sentence may use for them, the instance ids
    it names: their nouns first, then class words present in the sentence."""
    objects = scene_objects(scene)
    nyu = {i.id: i.nyu40 for i in scene.instances}
    words: dict[str, set[int]] = {}
    for o in objects:
        words.setdefault(o.noun, set()).add(o.id)
    low = text.lower()
    tokens = re.findall(r"[a-z]+", low)
    phrases = {" ".join(tokens[i:i + n]) for n in (1, 2) for i in range(len(tokens) - n + 1)
               if not _FUNCTION_WORDS & set(tokens[i:i + n])}
    for phrase in phrases - set(words):
        cid = _class_word(phrase)
        if cid is None:
            continue
        ids = {o.id for o in objects if nyu.get(o.id) == cid}
        if ids:
            words[phrase] = ids
    return objects, words


def _resolve(scene: Scene, ref: Reference, objects: list, words: dict[str, set[int]]
             ) -> list[int]:
    """`relations.resolve` with the sentence's words standing for the objects they name."""
    def named(o, word: str | None):
        return word is not None and o.id in words.get(word, set())

    renamed = [replace(o, noun=ref.noun) if named(o, ref.noun) else
               replace(o, noun=ref.anchor) if named(o, ref.anchor) else o for o in objects]
    return resolve(scene, Reference(-1, ref.noun, ref.relation, ref.anchor), objects=renamed)


def _phrase(ref: Reference) -> str:
    if ref.relation is None:
        return f"the {ref.noun}"
    return PHRASES[ref.relation][0].format(n=ref.noun, a=ref.anchor)


def _label(scene: Scene, instance_id: int) -> str:
    return scene.instance(instance_id).label


def _caption_noun(scene: Scene, instance_id: int) -> str:
    """The object's word as the captions use it, with its article: the last word of its noun
    ("wooden table" -> "a table"), the captions being written from such labels."""
    word = noun_of(_label(scene, instance_id)).split()[-1]
    return ("an " if word[:1] in "aeiou" else "a ") + word


def _ambiguous(scene: Scene, found: list[int], said: str) -> GroundingError:
    lines = []
    for i in found:
        refs = references(scene, i)
        hint = f"say \"{_phrase(refs[0])}\"" if refs and refs[0].relation else "no relation "\
            "singles it out"
        lines.append(f"{i} ({_label(scene, i)}: {hint})")
    return GroundingError(f"\"{said}\" matches {len(found)} objects: " + "; ".join(lines)
                          + "; name one with a relation, or pass its id as target=ID")


def _able(scene: Scene, action: str) -> list[int]:
    """Instances with a surface for `action` (all of them for actions that need none)."""
    from hsi.synth.supports import scene_supports

    need = SUPPORT_OF.get(action)
    if need is None:
        return [i.id for i in scene.instances]
    return sorted({s.instance_id for s in scene_supports(scene, need)})


def _can(scene: Scene, target: int, action: str) -> bool:
    return target in _able(scene, action)


def _affords(scene: Scene, target: int, action: str) -> None:
    need = SUPPORT_OF.get(action)
    if need is None:
        return
    able = _able(scene, action)
    if target not in able:
        others = ", ".join(f"{_label(scene, i)} ({i})" for i in able) or "nothing"
        raise GroundingError(f"{_label(scene, target)} ({target}) has no surface to {need} on; "
                             f"objects to {need} on here: {others}")


def ground(scene: Scene, text: str, target: int | None = None) -> Grounding:
    """The `Grounding` of `text` in `scene` (module docstring); `target` (an instance id)
    overrides the object the sentence names."""
    if not isinstance(text, str) or not text.strip():
        raise GroundingError("the instruction is empty: say what the person should do, e.g. "
                             "\"sit on the sofa\"")
    text = " ".join(text.split())
    action = action_of(text)
    objects, words = _vocabulary(scene, text)
    if target is not None:
        ids = {o.id for o in objects}
        if target not in ids:
            raise GroundingError(f"target={target}: no such object in scene {scene.name!r}; "
                                 f"objects: {', '.join(f'{o.id} ({o.noun})' for o in objects)}")
        action = action or "walk"
        _affords(scene, target, action)
        return Grounding(text, action, target, _label(scene, target), None,
                         f"target={target} given",
                         MOTION_TEXT[action].format(noun=_caption_noun(scene, target)))
    ref = parse_reference(text, sorted(words))
    if ref is None:
        if action is None or action == "walk" and not re.search(r"\b(to|towards?)\b", text):
            return Grounding(text, "free", None, None, None,
                             "no object of the scene named: free text, generated from the text "
                             "alone", text)
        labels = ", ".join(sorted({o.noun for o in objects}))
        raise GroundingError(f"\"{text}\" names no object of scene {scene.name!r}; objects "
                             f"here: {labels}")
    action = action or "walk"
    said = _phrase(ref)
    found = _resolve(scene, ref, objects, words)
    same = sorted(words.get(ref.noun, set()))
    note = ""
    if not found and ref.relation is not None and len(same) == 1:
        found, note = same, f"; \"{said}\" does not hold, but it is the only {ref.noun}"
    if not found:
        listed = ", ".join(f"{i} ({_label(scene, i)})" for i in same)
        raise GroundingError(f"\"{said}\": none of the {len(same)} {ref.noun} object(s) of "
                             f"scene {scene.name!r} ({listed}) is {ref.relation} "
                             f"{'the ' + ref.anchor if ref.anchor else ''}".rstrip()
                             + "; name it another way, or pass target=ID")
    if len(found) > 1:
        able = [i for i in found if _can(scene, i, action)]
        if not able:
            _affords(scene, found[0], action)
        if len(able) > 1:
            raise _ambiguous(scene, able, said)
        found, note = able, f"; the only {ref.noun} to {SUPPORT_OF[action]} on"
    target = found[0]
    _affords(scene, target, action)
    called = "" if ref.noun == noun_of(_label(scene, target)) else \
        f" ({_label(scene, target)}, called {ref.noun})"
    why = (f"\"{said}\" names only instance {target}{called or f' ({_label(scene, target)})'}"
           if ref.relation and not note else f"the only {ref.noun} in the scene{called}") + note
    return Grounding(text, action, target, _label(scene, target), said, why,
                     MOTION_TEXT[action].format(noun=_caption_noun(scene, target)))
