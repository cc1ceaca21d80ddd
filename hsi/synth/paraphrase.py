"""Paraphrases of `hsi.synth.language.describe_motion` captions: the same facts in other words.

`paraphrases(caption, rng, count)` splits a caption into its clauses, rewords each one (walk
steps, pace and direction, turns, sitting and lying verbs) and joins them in one of four styles,
seeded, so a captioned corpus can carry several texts per motion without changing what they say.
"""

from __future__ import annotations

import re
from collections.abc import Callable

import numpy as np

SUBJECTS = ("a person", "someone", "the person", "a human")
PACE = {"slowly": ("slowly", "at a slow pace", "leisurely"),
        "quickly": ("quickly", "briskly", "at a fast pace")}
DIRECTION = {"forward": ("forward", "ahead", "forwards"), "backward": ("backward", "backwards"),
             "in a circle clockwise": ("in a circle clockwise", "in a clockwise circle",
                                       "around in a circle clockwise", "in a circle"),
             "in a circle counterclockwise": ("in a circle counterclockwise",
                                              "in a counterclockwise circle",
                                              "around in a circle", "in a loop"),
             "to the left": ("to the left", "leftward"), "to the right": ("to the right",
                                                                          "rightward")}
TURN = {"left": ("turns left", "turns to the left"), "right": ("turns right",
                                                               "turns to the right"),
        "around": ("turns around", "turns back", "turns round")}
_WALK = re.compile(r"(?:(slowly|quickly) )?(walks|runs)(?: (\w+) steps?)?"
                   r"(?: (forward|backward|to the left|to the right"
                   r"|in a circle (?:counter)?clockwise))?"
                   r"(?: and turns (\w+))?")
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
    # moves of a standing body (hsi.synth.action_words)
    (r"turns around in place", ("turns around in place", "turns around on the spot",
                                "turns to face the other way", "turns back around")),
    (r"turns (left|right) in place", ("turns {0} in place", "turns to the {0} on the spot",
                                      "pivots to the {0}")),
    (r"jogs forward", ("jogs forward", "jogs straight ahead", "goes for a short jog forward",
                       "runs forward at an easy pace")),
    (r"runs forward quickly", ("runs forward quickly", "runs fast straight ahead",
                               "sprints forward", "dashes forward")),
    (r"steps sideways to the (left|right)", ("steps sideways to the {0}",
                                             "sidesteps to the {0}", "shuffles to the {0}")),
    (r"waves the (left|right) hand", ("waves the {0} hand", "waves with the {0} hand",
                                      "waves hello with the {0} hand", "waves the {0} arm")),
    (r"waves both hands over the head", ("waves both hands over the head",
                                         "waves both arms above the head",
                                         "waves with both hands up high")),
    (r"raises both arms above the head", ("raises both arms above the head",
                                          "lifts both arms up high", "puts both hands up",
                                          "raises both hands over the head")),
    (r"reaches up with the (left|right) hand", ("reaches up with the {0} hand",
                                                "raises the {0} arm up high",
                                                "stretches the {0} hand up")),
    (r"points (forward|to the left|to the right) with the (left|right) hand",
     ("points {0} with the {1} hand", "points {0} with the {1} arm",
      "uses the {1} hand to point {0}")),
    (r"claps (once|twice|\w+ times)", ("claps {0}", "claps the hands {0}",
                                        "claps their hands {0}")),
    (r"moves both arms around", ("moves both arms around", "moves both arms about",
                                 "swings both arms around in all directions")),
    (r"moves the (left|right) arm around", ("moves the {0} arm around",
                                            "moves the {0} arm about")),
    (r"brings the hands together", ("brings the hands together", "puts the hands together")),
    (r"throws (\w+) punches", ("throws {0} punches", "punches {0} times, alternating hands",
                                "boxes, throwing {0} punches")),
    (r"punches (once|twice|\w+ times) with the (left|right) fist",
     ("punches {0} with the {1} fist", "punches forward {0} with the {1} hand",
      "jabs {0} with the {1} fist")),
    (r"picks something up from the floor", ("picks something up from the floor",
                                            "picks up an object from the ground",
                                            "lifts something off the floor")),
    (r"bends down", ("bends down", "bends over", "leans down")),
    (r"squats down", ("squats down", "crouches down", "does a squat")),
    (r"stands back up", ("stands back up", "stands up again", "rises again")),
    (r"jumps forward", ("jumps forward", "leaps forward", "jumps ahead")),
    (r"jumps forward (once|twice|\w+ times)", ("jumps forward {0}", "leaps forward {0}",
                                                "hops forward {0}")),
    (r"jumps (once|twice|\w+ times) on the spot", ("jumps {0} on the spot",
                                                    "jumps {0} in place",
                                                    "jumps up and down {0}")),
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
        if p.startswith("turns ") and not p.endswith(" in place") and clauses:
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


def distinct_rewordings(caption: str, count: int, make: Callable[[], str]) -> list[str]:
    """Up to `count` distinct texts of `make()` that differ from `caption`, in 8 x `count`
    tries at most (a caption with few wordings gives fewer)."""
    out: list[str] = []
    for _ in range(8 * count):
        if len(out) == count:
            break
        text = make()
        if text != caption and text not in out:
            out.append(text)
    return out


def paraphrases(caption: str, rng: np.random.Generator, count: int) -> list[str]:
    """Up to `count` distinct rewordings of `caption` that differ from it (seeded)."""
    _, clauses = split_clauses(caption)
    return distinct_rewordings(caption, count, lambda: f"{_pick(SUBJECTS, rng)} "
                               f"{join_clauses([reword(c, rng) for c in clauses], rng)}.")
