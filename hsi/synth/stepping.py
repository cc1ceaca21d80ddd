"""Ways of travelling on foot beyond walking straight ahead: circles and arcs (paths for
`hsi.synth.walk`), walking backwards, stepping sideways, turning on the spot.

- `circle_path` / `arc_path`: ground paths `(N, 2)` that start at a point, tangent to a
  heading, and turn left (counter-clockwise) or right by a total angle on a radius; the walk
  engine smooths them and shortens its steps in the turn.
- `reversed_tracks`: a walk played backwards in time is a walk backwards: the body faces away
  from where it goes, the toe lands before the heel and every planted foot stays planted (a
  time reversal keeps a still foot still), so no sliding is added.
- `sidestep_tracks`: side steps with `posing.step_turn`, the leading foot opening first and the
  other closing, the pelvis moving with them, each foot planted exactly while the other steps.
- `turn_tracks`: a step-turn on the spot by a given angle (the feet re-placed around the same
  centre).
"""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np

from hsi.synth.parametric_body import BodyShape, PoseTracks, forward_of
from hsi.synth.posing import stance_ankles, step_turn


def arc_path(start_xy, heading: float, radius: float, degrees: float, spacing: float = 0.05
             ) -> np.ndarray:
    """Points `(N, 2)` of an arc from `start_xy`, tangent to `heading` (radians, the walk
    engine's yaw: 0 faces +y), turning left for `degrees` > 0 and right for < 0."""
    if radius <= 0 or degrees == 0:
        raise ValueError(f"arc_path: radius must be > 0 and degrees non-zero, got {radius}, "
                         f"{degrees}")
    sign = 1.0 if degrees > 0 else -1.0
    start = np.asarray(start_xy, float)[:2]
    fwd = forward_of(heading)[:2]
    left = np.array([-fwd[1], fwd[0]])
    centre = start + sign * radius * left
    a0 = math.atan2(*(start - centre)[::-1])
    total = math.radians(abs(degrees))
    n = max(8, int(math.ceil(radius * total / spacing)) + 1)
    a = a0 + sign * np.linspace(0.0, total, n)
    return centre + radius * np.stack([np.cos(a), np.sin(a)], axis=-1)


def circle_path(start_xy, heading: float, radius: float, clockwise: bool = False,
                degrees: float = 360.0) -> np.ndarray:
    """A full circle (or `degrees` of one) from `start_xy`, see `arc_path`."""
    return arc_path(start_xy, heading, radius, -degrees if clockwise else degrees)


def reversed_tracks(tracks: PoseTracks) -> PoseTracks:
    """Every track of `tracks` in reverse frame order (module docstring)."""
    return PoseTracks(**{f.name: (None if getattr(tracks, f.name) is None
                                  else getattr(tracks, f.name)[::-1].copy())
                         for f in fields(PoseTracks)})


def sidestep_tracks(shape: BodyShape, last: PoseTracks, rng: np.random.Generator, fps: float,
                    *, to_left: bool, steps: int, step: float) -> PoseTracks:
    """`steps` side steps of `step` m each (the leading foot opens by `step`, the trailing
    one closes by as much) from the standing frame `last`; the first frame stands as `last`
    does (the arms hang: a sequence re-derives its wrist targets)."""
    if steps < 1 or not 0.05 <= step <= 0.25:
        raise ValueError(f"sidestep_tracks: steps must be >= 1 and step within 0.05-0.25 m, "
                         f"got {steps}, {step}")
    yaw = float(last.pelvis_yaw[0])
    side = forward_of(yaw + (math.pi / 2 if to_left else -math.pi / 2))
    ankles, foot_yaw = np.asarray(last.ankles[0], float), np.asarray(last.foot_yaw[0], float)
    z = float(last.pelvis[0, 2])
    parts: list[PoseTracks] = []
    for _ in range(steps):
        nxt = ankles + side * step
        nxt[:, 2] = ankles[:, 2]
        tr = step_turn(shape, rng, fps, ankles0=ankles, yaw0=yaw, ankles1=nxt, yaw1=yaw,
                       pelvis_z=z, foot_yaw0=foot_yaw, foot_yaw1=foot_yaw,
                       duration=float(rng.uniform(0.75, 1.05)), lead=0 if to_left else 1)
        parts.append(tr.slice(1, tr.num_frames) if parts else tr)
        ankles = nxt
    return PoseTracks.concatenate(parts)


def turn_tracks(shape: BodyShape, last: PoseTracks, rng: np.random.Generator, fps: float,
                degrees: float) -> PoseTracks:
    """A step-turn on the spot by `degrees` (+ = left) from the standing frame `last`."""
    if not 20.0 <= abs(degrees) <= 200.0:
        raise ValueError(f"turn_tracks: a step-turn turns 20-200 degrees, got {degrees}")
    a0 = np.asarray(last.ankles[0], float)
    yaw0 = float(last.pelvis_yaw[0])
    yaw1 = yaw0 + math.radians(degrees)
    width = float(np.linalg.norm(a0[0, :2] - a0[1, :2]))
    a1 = stance_ankles(shape, a0.mean(0)[:2], yaw1, width)
    a1[:, 2] = a0[:, 2]
    return step_turn(shape, rng, fps, ankles0=a0, yaw0=yaw0, ankles1=a1, yaw1=yaw1,
                     pelvis_z=float(last.pelvis[0, 2]), foot_yaw0=last.foot_yaw[0])


__all__ = ["arc_path", "circle_path", "reversed_tracks", "sidestep_tracks", "turn_tracks"]
