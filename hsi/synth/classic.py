"""The classic caption programme: 2-4 seeded phases of the HUMANISE actions (walks at a slow,
normal or fast pace, idles, sit down / stand up on a chair, lie down / get up on a bed), each
support a free-standing `Support` in front of the body; `tools/make_caption_corpus.py --mix
classic` cuts its windows. `hsi.synth.everyday` is the programme of the other mixes.
"""

from __future__ import annotations

import math

import numpy as np

from hsi.synth.parametric_body import BodyShape
from hsi.synth.sequence import MotionSequence
from hsi.synth.supports import free_support
from msq.motion import Motion


def walk_speed(rng: np.random.Generator) -> float | None:
    """A pace for one walk: slow, the style's own (None), or fast."""
    pace = rng.choice(["slow", "normal", "fast"], p=[0.25, 0.5, 0.25])
    return (float(rng.uniform(0.38, 0.55)) if pace == "slow" else
            float(rng.uniform(1.8, 2.1)) if pace == "fast" else None)


def synth_programme(seed: int, fps: float = 30.0) -> Motion:
    """One seeded compound motion of 2-4 phases (the module docstring); a planner refusal for the
    seed drops the phase that failed and keeps what was built before it."""
    rng = np.random.default_rng(seed)
    shape = BodyShape.sample(rng)
    seq = MotionSequence(shape, rng, start_yaw=float(rng.uniform(-math.pi, math.pi)), fps=fps)
    for _ in range(int(rng.integers(2, 5))):
        here = seq.last.ankles[0].mean(0)[:2]
        kind = str(rng.choice(["walk", "sit", "lie", "hold"], p=[.45, .3, .13, .12]))
        speed = walk_speed(rng)
        saved = (list(seq.parts), list(seq.segments), seq.state, seq.plan)
        try:
            if kind == "walk":
                ang = rng.uniform(-math.pi, math.pi)
                # a fast walk only reaches its pace on a long path (walk.effective_speed)
                dist = rng.uniform(1.0, 4.0) if speed is None or speed < 1 else rng.uniform(5, 9)
                seq.walk_to(here + dist * np.array([math.cos(ang), math.sin(ang)]), speed)
            elif kind == "hold":
                seq.hold(float(rng.uniform(0.8, 2.5)))
            else:
                sup = free_support(rng, here, kind)
                seq.walk_to_support(sup, action=kind, speed=speed)
                if kind == "sit":
                    seq.sit_down(sup, hold_s=float(rng.uniform(0.5, 3.0))).stand_up()
                else:
                    seq.lie_down(sup, hold_s=float(rng.uniform(0.5, 2.5))).get_up()
        except Exception:  # noqa: BLE001 (planner refusal: roll the phase back, go on)
            seq.parts, seq.segments, seq.state, seq.plan = saved
    if not seq.segments:
        seq.hold(float(rng.uniform(2.0, 4.0)))
    m = seq.motion()
    return m.copy(meta=dict(m.meta, seed=int(seed)))


__all__ = ["synth_programme", "walk_speed"]
