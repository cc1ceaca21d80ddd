"""HUMANISE-like sentences for samples in scenes, and free-text captions of motions.

Instructions (`instruction`): an action verb phrase ("walk to", "sit on", "stand up from", "lie
on", each with paraphrases), then a referring expression for the target: "the sofa" when the
label is unique in the room, else the label with a spatial relation that singles it out ("the
chair next to the desk", "the armchair facing the sofa", "the bookshelf near the door"; see
`hsi.synth.relations`), worded by one of a few templates. Every choice is seeded. `parse_reference`
reads a generated sentence back into a `Reference`, so a test can check that the TEXT, not only
the structure it came from, resolves to exactly the target.

Captions (`describe_motion`): measured facts in words, for motion-only training: "a person walks
four steps forward and sits down on a chair." The segments (`hsi.synth.segments.Segment`: walk,
stand, sit, lie, ground) come from the synthesis or from `segment_motion`; per walk: the number
of steps (`count_steps`) or of hops (flights with both feet off the ground and both swinging),
the direction of travel relative to the initial facing, a turn of more than 45 degrees, and a
speed word (mean pelvis speed over the frames that move faster than 0.25 m/s, so pauses do not
count: below 0.6 m/s "slowly", above 1.5 "quickly", above 2.2 m/s or mostly flights a run);
walks separated by short stands are one walk; a walk that turns more than 300 degrees walks
"in a circle" (clockwise or counterclockwise); turns on the spot, side steps, gestures, crouches
and jumps are worded by `hsi.synth.action_words`; per sit-down and stand-up: "slowly" when the
pelvis takes more than 2.5 s from 10 % to 90 % of its travel, "quickly" under 0.8 s.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from hsi.synth.action_words import ACTIONS, action_clause, number_word
from hsi.synth.relations import RELATIONS, Reference, RelationConfig, noun_of, refer
from hsi.synth.segments import (
    Segment,
    count_hops,
    count_steps,
    facing,
    heading_turn,
    segment_motion,
)

VERBS: dict[str, tuple[str, ...]] = {
    "walk": ("walk to {ref}", "go to {ref}", "walk over to {ref}", "approach {ref}",
             "head to {ref}"),
    "sit": ("sit on {ref}", "sit down on {ref}", "take a seat on {ref}", "have a seat on {ref}",
            "go and sit on {ref}"),
    "stand up": ("stand up from {ref}", "get up from {ref}", "rise from {ref}",
                 "stand up from sitting on {ref}"),
    "lie": ("lie on {ref}", "lie down on {ref}", "go and lie down on {ref}",
            "lie down on {ref} and rest"),
}
# wordings of each relation; {n} the target noun, {a} the anchor noun
PHRASES: dict[str, tuple[str, ...]] = {
    "next to": ("the {n} next to the {a}", "the {n} beside the {a}", "the {n} by the {a}",
                "the {n} that is next to the {a}"),
    "facing": ("the {n} facing the {a}", "the {n} that faces the {a}",
               "the {n} opposite the {a}"),
    "near": ("the {n} near the {a}", "the {n} close to the {a}", "the {n} that is near the {a}"),
    "in the corner": ("the {n} in the corner", "the {n} in the corner of the room"),
    "near the door": ("the {n} near the door", "the {n} by the door"),
    "closest to": ("the {n} closest to the {a}", "the {n} nearest to the {a}",
                   "the {n} nearest the {a}"),
    "farthest from": ("the {n} farthest from the {a}", "the {n} furthest from the {a}"),
}

@dataclass(frozen=True)
class Instruction:
    """A sentence, the reference it names, and whether that reference is `unique` in the room
    (False only for `instruction(..., allow_ambiguous=True)` fallbacks)."""

    text: str
    reference: Reference
    action: str
    unique: bool = True


def reference_phrase(ref: Reference, rng: np.random.Generator) -> str:
    """"the chair next to the desk": the reference in words (a seeded template)."""
    if ref.relation is None:
        return f"the {ref.noun}"
    options = PHRASES[ref.relation]
    return options[int(rng.integers(len(options)))].format(n=ref.noun, a=ref.anchor)


def instruction(scene: Any, action: str, target_id: int, rng: np.random.Generator,
                cfg: RelationConfig | None = None, *, allow_ambiguous: bool = False,
                ) -> Instruction | None:
    """A seeded HUMANISE-like sentence for `action` on instance `target_id`. When no reference
    singles the target out in this room: None, or with `allow_ambiguous` the bare noun
    (`unique` False: a data set should drop such samples, a preview may show them)."""
    ref = refer(scene, target_id, rng, cfg)
    unique = ref is not None
    if ref is None:
        if not allow_ambiguous:
            return None
        ref = Reference(target_id, noun_of(scene.instance(target_id).label))
    verbs = VERBS[action]
    text = verbs[int(rng.integers(len(verbs)))].format(ref=reference_phrase(ref, rng))
    return Instruction(text, ref, action, unique)


def _phrase_regex(template: str, nouns: list[str]) -> re.Pattern[str]:
    alt = "|".join(re.escape(n) for n in sorted(nouns, key=len, reverse=True))
    anchors = "|".join(re.escape(n) for n in sorted({*nouns, "door"}, key=len, reverse=True))
    body = re.escape(template).replace(re.escape("{n}"), f"(?P<n>{alt})")
    body = body.replace(re.escape("{a}"), f"(?P<a>{anchors})")
    return re.compile(rf"(?:^|\s){body}(?=$|[\s.,!?])")


def parse_reference(text: str, nouns: list[str], target_id: int = -1) -> Reference | None:
    """The reference a sentence makes, for the scene's `nouns`: the longest matching relation
    template, else "the <noun>"; None when no noun is named."""
    low = text.lower()
    best: tuple[int, Reference] | None = None
    for relation in RELATIONS:
        for template in PHRASES[relation]:
            m = _phrase_regex(template, nouns).search(low)
            if m and (best is None or len(m.group(0)) > best[0]):
                anchor = m.groupdict().get("a") or ("door" if relation == "near the door"
                                                    else None)
                best = (len(m.group(0)), Reference(target_id, m.group("n"), relation, anchor))
    if best:
        ref = best[1]
        if ref.anchor == "door" and ref.relation in ("near", "next to"):  # "by the door"
            ref = Reference(target_id, ref.noun, "near the door", "door")
        return ref
    m = _phrase_regex("the {n}", nouns).search(low)
    return Reference(target_id, m.group("n")) if m else None


# -- captions of motions --------------------------------------------------------------------------
def _article(label: str) -> str:
    return ("an " if label[:1] in "aeiou" else "a ") + label


def _transition_time(z: np.ndarray, fps: float) -> float:
    """10-90 % time (s) of a monotone-ish pelvis height track `(T,)` from its first value to its
    last."""
    if len(z) < 2 or abs(z[-1] - z[0]) < 1e-3:
        return 0.0
    s = (z - z[0]) / (z[-1] - z[0])
    t10 = int(np.argmax(s >= 0.1))
    t90 = int(np.argmax(s >= 0.9))
    return max(t90 - t10, 0) / fps


MOVING_SPEED = 0.25  # m/s of the pelvis: slower frames of a walk segment are pauses, not pace


def _walk_clause(j: np.ndarray, fps: float) -> str:
    steps, hops = count_steps(j, fps), count_hops(j, fps)
    p = j[:, 0, :2]
    v = np.linalg.norm(np.diff(p, axis=0), axis=1) * fps
    # the pace of the walking itself: pauses merged into a walk (merge_walks) and the start and
    # stop ramps would otherwise make most walks read "slowly"
    moving = v > MOVING_SPEED
    if len(v) == 0:
        speed = 0.0
    elif moving.mean() > 0.1:
        speed = float(v[moving].mean())
    else:  # hardly moving at all: the plain mean says "slowly" as it should
        speed = float(v.mean())
    f0 = facing(j[:1])[0]
    move = p[-1] - p[0]
    # both feet swing in every flight of a hop (two swings per flight), one foot in a run's
    if hops and steps <= 2 * hops + 1:
        words = ["hops", f"{number_word(hops)} time{'s' if hops != 1 else ''}"]
    else:
        words = ["runs" if speed > 2.2 or hops >= max(2, steps // 2) else "walks"]
        if words[0] == "walks" and (speed < 0.6 or speed > 1.5):
            words.insert(0, "slowly" if speed < 0.6 else "quickly")
        if steps:
            words.append(f"{number_word(steps)} step{'s' if steps != 1 else ''}")
    turn = heading_turn(j)
    if abs(turn) > 300:
        words.append("in a circle " + ("counterclockwise" if turn > 0 else "clockwise"))
        return " ".join(w for w in words if w)
    if np.linalg.norm(move) > 0.3:
        ang = math.degrees(math.atan2(f0[0] * move[1] - f0[1] * move[0], f0 @ move))
        words.append("forward" if abs(ang) <= 45 else "backward" if abs(ang) >= 135
                     else "to the left" if ang > 0 else "to the right")
    clause = " ".join(w for w in words if w)
    if abs(turn) > 135:
        clause += " and turns around"
    elif abs(turn) > 45:
        clause += f" and turns {'left' if turn > 0 else 'right'}"
    return clause


def _pace(seconds: float) -> str:
    return " slowly" if seconds > 2.5 else " quickly" if 0 < seconds < 0.8 else ""


def merge_walks(segments: list[Segment], gap: int) -> list[Segment]:
    """Walk segments joined across stands shorter than `gap` frames (hops, pauses mid-walk)."""
    out: list[Segment] = []
    for seg in segments:
        if (seg.action == "walk" and len(out) >= 2 and out[-1].action == "stand"
                and len(out[-1]) < gap and out[-2].action == "walk"):
            out[-2:] = [Segment("walk", out[-2].start, seg.stop, target=out[-2].target)]
        else:
            out.append(seg)
    return out


def describe_motion(motion: Any, action_segments: list[Segment] | None = None,
                    target: str | None = None, merge_s: float = 1.5) -> str:
    """A caption of `motion` (joints `(T, 22, 3)` and fps) from its segments (None: detected
    with `segment_motion`); `target` names the object sat or lain on ("chair") where a
    segment carries none; walks separated by stands shorter than `merge_s` s count as one.
    Module docstring for the rules."""
    j = np.asarray(motion.joints, np.float64)
    fps = float(motion.fps)
    segs = action_segments if action_segments is not None else segment_motion(motion)
    segs = merge_walks(segs, round(merge_s * fps))
    clauses: list[str] = []
    prev: str | None = None
    for k, seg in enumerate(segs):
        obj = seg.target or target
        part = j[seg.start:seg.stop]
        if seg.action == "walk" and len(part) > 1:
            clauses.append(_walk_clause(part, fps))
        elif seg.action == "sit":
            where = f" on {_article(obj)}" if obj else ""
            if prev in (None,):
                clauses.append(f"sits{where}")
            elif prev in ("walk", "stand"):
                hold = seg.hold or (seg.stop, seg.stop)
                z = j[max(seg.start - round(fps), 0):hold[0] + 1, 0, 2]
                clauses.append(f"sits down{where}{_pace(_transition_time(z, fps))}")
        elif seg.action == "lie":
            where = f" on {_article(obj)}" if obj else " on the floor"
            clauses.append(f"lies{where}" if prev is None else f"lies down{where}")
        elif seg.action in ACTIONS and len(part) > 1:
            clauses.append(action_clause(seg.action, part, fps))
        elif seg.action == "ground":
            clauses.append("sits up" if prev == "lie" else "sits on the floor" if prev is None
                           else "crouches down")
        elif seg.action == "stand":
            if prev == "sit":
                rest = segs[k - 1].hold or (segs[k - 1].start, segs[k - 1].stop)
                z = j[rest[1] - 1:min(seg.start + round(2 * fps), len(j)), 0, 2]
                z = z[:int(np.argmax(z)) + 1]
                clauses.append(f"stands up{_pace(_transition_time(z, fps))}")
            elif prev in ("lie", "ground"):
                clauses.append("gets up")
            elif prev is None and len(segs) == 1:
                clauses.append("stands still")
        prev = seg.action if seg.action != "sit" or prev not in ("lie", "ground") else prev
    if not clauses:
        clauses = ["moves"]
    text = clauses[0] if len(clauses) == 1 else ", ".join(clauses[:-1]) + " and " + clauses[-1]
    return f"a person {text}."
