"""Seeded everyday programmes: the moves people ask a text-to-motion model for, chained.

The HUMANISE actions (walk to, sit, stand up, lie) are a small part of what a sentence asks:
"walk in a circle", "step to the left", "turn around", "wave", "clap", "jump forward", "pick
something up". `everyday_programme(seed)` draws 1-4 phases from `EverydayMix` on one seeded
body and walk style, each one of:

- walk: straight, at a slow, normal or fast pace; circle: a full loop of radius 0.6-1.1 m, either
  way; arc: 60-160 degrees of a 1-3 m radius; backward: 1-2.5 m facing away, 0.5-0.9 m/s;
- sidestep: 2-5 steps of 0.15-0.25 m to one side; turn: 90-180 degrees on the spot;
- gesture (`hsi.synth.gestures`): wave, raise, point, clap, punch;
- crouch (`hsi.synth.in_place`): squat or pick up; jump: on the spot or forward;
- sit / lie on a free-standing chair or bed, hold: standing still;
- run (`hsi.synth.running`): 6-14 m straight ahead, from a jog to a fast run; floor
  (`hsi.synth.floor`): lie down on the floor and get up. Both weigh 0 in the default mix (whose
  corpus was built before them); `ACTIVE_MIX` draws them.

A short stand (0.3-1.0 s) comes before every move of a standing body, so a caption window can
start or end next to it and hold that move alone. A phase the planner refuses is rolled back.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from hsi.synth.gestures import GESTURES
from hsi.synth.parametric_body import BodyShape
from hsi.synth.sequence import MotionSequence
from hsi.synth.stepping import arc_path, circle_path
from hsi.synth.supports import free_support
from msq.motion import Motion

# synthesis phase -> caption action of `describe_motion` (hsi.synth.action_words)
PHASE_TO_CAPTION = {"turn in place": "turn", "sidestep": "sidestep", "wave": "wave",
                    "raise": "raise", "point": "point", "clap": "clap", "punch": "punch",
                    "squat": "squat", "pick up": "pick up", "jump": "jump", "run": "run",
                    "free pose": "free pose"}


@dataclass(frozen=True)
class EverydayMix:
    """Relative weights of the phase kinds (module docstring)."""

    walk: float = 0.12
    circle: float = 0.07
    arc: float = 0.05
    backward: float = 0.07
    sidestep: float = 0.06
    turn: float = 0.07
    gesture: float = 0.22
    crouch: float = 0.07
    jump: float = 0.09
    sit: float = 0.08
    lie: float = 0.04
    hold: float = 0.06
    # last, and 0 here: zero weights at the end leave every draw of the other kinds as it
    # was, so the default mix's seeds keep the programmes its corpus was built from
    run: float = 0.0
    floor: float = 0.0
    free: float = 0.0

    def draw(self, rng: np.random.Generator) -> str:
        names = [f.name for f in fields(self)]
        w = np.array([getattr(self, n) for n in names], float)
        return str(rng.choice(names, p=w / w.sum()))


ACTIVE_MIX = EverydayMix(run=0.3, floor=0.12)  # with runs and the floor (make_caption_corpus)
BROAD_MIX = EverydayMix(run=0.3, floor=0.12, free=0.2)  # and free poses (hsi.synth.free_pose)


def _pace(rng: np.random.Generator) -> float | None:
    pace = rng.choice(["slow", "normal", "fast"], p=[0.25, 0.5, 0.25])
    return (float(rng.uniform(0.4, 0.6)) if pace == "slow" else
            float(rng.uniform(1.5, 1.9)) if pace == "fast" else None)


def _phase(seq: MotionSequence, kind: str, rng: np.random.Generator) -> None:
    here = seq.last.ankles[0].mean(0)[:2]
    yaw = float(seq.last.pelvis_yaw[0])
    if kind == "walk":
        speed = _pace(rng)
        ang = yaw + math.pi / 2 + rng.uniform(-math.pi, math.pi)  # walk engine yaw 0 faces +y
        dist = rng.uniform(1.5, 4.0) if speed is None or speed < 1 else rng.uniform(4.0, 7.0)
        seq.walk_to(here + dist * np.array([math.cos(ang), math.sin(ang)]), speed)
    elif kind == "circle":
        path = circle_path(here, yaw, float(rng.uniform(0.6, 1.1)), bool(rng.random() < 0.5),
                           float(rng.uniform(340.0, 380.0)))
        seq.walk_path(path, speed=float(rng.uniform(0.8, 1.1)))
    elif kind == "arc":
        sign = 1.0 if rng.random() < 0.5 else -1.0
        seq.walk_path(arc_path(here, yaw, float(rng.uniform(1.0, 3.0)),
                               sign * float(rng.uniform(60.0, 160.0))))
    elif kind == "backward":
        dist = float(rng.uniform(1.0, 2.5))
        back = here - dist * np.array([-math.sin(yaw), math.cos(yaw)])
        seq.walk_path(np.stack([here, back]), speed=float(rng.uniform(0.5, 0.9)), backward=True)
    elif kind == "sidestep":
        seq.sidestep(bool(rng.random() < 0.5), int(rng.integers(2, 6)),
                     float(rng.uniform(0.15, 0.25)))
    elif kind == "turn":
        seq.turn(float(rng.choice([-1.0, 1.0]) * rng.uniform(90.0, 180.0)))
    elif kind == "gesture":
        seq.gesture(str(rng.choice(GESTURES)))
    elif kind == "crouch":
        seq.crouch()
    elif kind == "jump":
        seq.jump()
    elif kind == "run":
        seq.run()
    elif kind == "floor":
        seq.lie_down(None, hold_s=float(rng.uniform(0.5, 2.0))).get_up()
    elif kind == "free":
        seq.free_pose()
    elif kind == "hold":
        seq.hold(float(rng.uniform(1.0, 3.0)))
    else:  # sit or lie on a free-standing support in front of the body
        sup = free_support(rng, here, kind)
        seq.walk_to_support(sup, action=kind)
        if kind == "sit":
            seq.sit_down(sup, hold_s=float(rng.uniform(0.5, 2.5))).stand_up()
        else:
            seq.lie_down(sup, hold_s=float(rng.uniform(0.5, 2.0))).get_up()


def everyday_programme(seed: int, fps: float = 30.0, mix: EverydayMix | None = None) -> Motion:
    """One seeded programme of 1-4 everyday phases (module docstring); meta "segments" as
    `MotionSequence.motion` writes them, plus the seed."""
    mix = mix or EverydayMix()
    rng = np.random.default_rng([int(seed), 17])
    shape = BodyShape.sample(rng)
    seq = MotionSequence(shape, rng, start_yaw=float(rng.uniform(-math.pi, math.pi)), fps=fps)
    for _ in range(int(rng.choice([1, 2, 3, 4], p=[0.3, 0.3, 0.25, 0.15]))):
        kind = mix.draw(rng)
        saved = (list(seq.parts), list(seq.segments), seq.state, seq.plan)
        try:
            if kind not in ("sit", "lie", "walk", "hold"):
                seq.hold(float(rng.uniform(0.3, 1.0)))
            _phase(seq, kind, rng)
        except (ValueError, RuntimeError):  # a planner refusal: roll the phase back
            seq.parts, seq.segments, seq.state, seq.plan = saved
    seq.hold(float(rng.uniform(0.3, 0.8)))
    m = seq.motion()
    return m.copy(meta=dict(m.meta, seed=int(seed), programme="everyday"))


__all__ = ["ACTIVE_MIX", "BROAD_MIX", "EverydayMix", "PHASE_TO_CAPTION", "everyday_programme"]
