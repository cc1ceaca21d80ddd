"""Paraphrases of `hsi.synth.language.describe_motion` captions: the same facts in other words.

`paraphrases(caption, rng, count)` splits a caption into its clauses, rewords each one (walk
steps, pace and direction, turns, sitting and lying verbs) and joins them in one of four styles,
seeded, so a captioned corpus can carry several texts per motion without changing what they say.
"""

from __future__ import annotations

import re

import numpy as np

SUBJECTS = ("a person", "someone", "the person", "a human")
PACE = {"slowly": ("slowly", "at a slow pace", "leisurely"),
        "quickly": ("quickly", "briskly", "at a fast pace")}
DIRECTION = {"forward": ("forward", "ahead", "forwards"), "backward": ("backward", "backwards"),
             "to the left": ("to the left", "leftward"), "to the right": ("to the right",
                                                                          "rightward")}
TURN = {"left": ("turns left", "turns to the left"), "right": ("turns right",
                                                               "turns to the right"),
        "around": ("turns around", "turns back", "turns round")}
_WALK = re.compile(r"(?:(slowly|quickly) )?(walks|runs)(?: (\w+) steps?)?"
                   r"(?: (forward|backward|to the left|to the right))?(?: and turns (\w+))?")
_FIXED = [  # (pattern, alternatives); \1.. are the pattern's groups
    (r"hops one time(?: and turns (\w+))?", ("hops once{t}", "jumps once{t}", "does one hop{t}")),
    (r"hops (\w+) times(?: and turns (\w+))?", ("hops {0} times{t}", "jumps {0} times{t}",
                                                 "does {0} hops{t}")),
    (r"sits down( on an? \w+)?( slowly| quickly)?",
     ("sits down{0}{1}", "takes a seat{0}{1}", "sits{0}{1}", "goes to sit down{0}{1}")),
    (r"sits on (an? \w+)", ("sits on {0}", "is seated on {0}", "is sitting on {0}")),
    (r"stands up( slowly| quickly)?", ("stands up{0}", "gets up{0}", "rises to their feet{0}",
                                      "gets to their feet{0}")),
    (r"lies down on (\w+ \w+)", ("lies down on {0}", "lays down on {0}", "reclines on {0}",
                                  "lies down flat on {0}")),
    (r"lies on (\w+ \w+)", ("lies on {0}", "is lying on {0}", "rests lying on {0}")),
    (r"gets up", ("gets up", "gets back up", "rises", "gets up again")),
    (r"stands still", ("stands still", "stands in place", "remains standing",
                       "stays standing still")),
    (r"sits up", ("sits up", "sits upright")),
    (r"crouches down", ("crouches down", "squats down")),
    (r"sits on the floor", ("sits on the floor", "is seated on the floor")),
    (r"moves", ("moves", "moves around")),
]
_PACE_WORD = {" slowly": (" slowly", " carefully and slowly"), " quickly": (" quickly",
                                                                           " rapidly")}


def _pick(options: tuple[str, ...], rng: np.random.Generator) -> str:
    return options[int(rng.integers(len(options)))]


def split_clauses(caption: str) -> tuple[str, list[str]]:
    """("a person", clauses) of a `describe_motion` caption ("a person A, B and C.")."""
    body = caption.strip().rstrip(".")
    subject = "a person"
    if body.startswith(subject + " "):
        body = body[len(subject) + 1:]
    parts = body.split(", ")
    parts = parts[:-1] + parts[-1].split(" and ")
    clauses: list[str] = []
    for p in parts:  # "and turns left" belongs to the walk before it
        if p.startswith("turns ") and clauses:
            clauses[-1] += " and " + p
        else:
            clauses.append(p)
    return subject, clauses


def _reword_walk(m: re.Match, rng: np.random.Generator) -> str:
    pace, verb, steps, direction, turn = m.groups()
    where = f" {_pick(DIRECTION[direction], rng)}" if direction else ""
    how = f" {_pick(PACE[pace], rng)}" if pace else ""
    if steps and verb == "walks":
        s = f"{steps} step{'s' if steps != 'one' else ''}"
        core = _pick((f"walks {s}{where}", f"takes {s}{where}", f"walks{where} for {s}"), rng)
    else:
        core = _pick((f"{verb}{where}", f"{verb}{where}") if verb == "runs" else
                     (f"walks{where}", f"moves{where} on foot"), rng)
        if steps:
            core += f" for {steps} step{'s' if steps != 'one' else ''}"
    core += how
    if turn:
        core += f" and {_pick(TURN.get(turn, (f'turns {turn}',)), rng)}"
    return core


def reword(clause: str, rng: np.random.Generator) -> str:
    """One clause in other words with the same facts; unknown clauses stay as they are."""
    m = _WALK.fullmatch(clause)
    if m:
        return _reword_walk(m, rng)
    for pattern, options in _FIXED:
        m = re.fullmatch(pattern, clause)
        if m:
            groups = [g or "" for g in m.groups()]
            groups = [_pick(_PACE_WORD[g], rng) if g in _PACE_WORD else g for g in groups]
            turn = f" and {_pick(TURN[groups[-1]], rng)}" if pattern.startswith("hops") \
                and groups and groups[-1] in TURN else ""
            return _pick(options, rng).format(*groups, t=turn)
    return clause


def join_clauses(clauses: list[str], rng: np.random.Generator) -> str:
    if len(clauses) == 1:
        return clauses[0]
    style = int(rng.integers(4))
    if style == 0:
        return ", ".join(clauses[:-1]) + " and " + clauses[-1]
    if style == 1:
        return ", then ".join(clauses)
    if style == 2:
        return "first " + ", then ".join(clauses[:-1]) + " and finally " + clauses[-1]
    return ", ".join(clauses[:-1]) + ", and then " + clauses[-1]


def paraphrases(caption: str, rng: np.random.Generator, count: int) -> list[str]:
    """Up to `count` distinct rewordings of `caption` that differ from it (seeded)."""
    _, clauses = split_clauses(caption)
    out: list[str] = []
    for _ in range(8 * count):
        if len(out) == count:
            break
        text = f"{_pick(SUBJECTS, rng)} {join_clauses([reword(c, rng) for c in clauses], rng)}."
        if text != caption and text not in out:
            out.append(text)
    return out
