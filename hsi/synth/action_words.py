"""Caption clauses for the moves of a standing body, each from facts measured on its frames:
turning on the spot, side steps, arm gestures, crouches and jumps (`describe_motion` calls
`action_clause` for segments of these actions).

What is measured (joints `(T, 22, 3)`, z-up; "left"/"right" are the body's own sides, the
SMPL left wrist is joint 20):
- turn: the total facing change (`segments.facing`): over 135 degrees "turns around", else
  left or right.
- sidestep: the pelvis displacement across the initial facing (left or right).
- wave / raise: a hand is "up" when its wrist rises more than `UP_M` above its shoulder; both
  up and above the head: "over the head" / "both arms"; one: that side's hand.
- point: the hand farthest from its shoulder horizontally, at its most extended frame; its
  direction against the initial facing (forward, left, right).
- clap: the number of runs of frames with the wrists closer than `CLAP_M`.
- punch: per hand, the number of runs with the wrist in front of its shoulder by more than
  `PUNCH_REACH` of the arm's length; one hand or both.
- squat / pick up: a wrist lower than `FLOOR_REACH_M` above the feet is a pick-up.
- jump: `segments.count_hops` flights, and the pelvis displacement along the initial facing
  (over 0.3 m: forward).
- run: the fastest pelvis ground speed held for `RUN_HOLD_S` (a jog below `JOG_MPS`, fast from
  `FAST_MPS`); backwards when the pelvis moves against the initial facing.
"""

from __future__ import annotations

import numpy as np

from hsi.synth.segments import count_hops, facing, heading_turn

UP_M = 0.1           # m a wrist rises above its shoulder to count as raised
CLAP_M = 0.12        # m between the wrists: the hands meet
PUNCH_REACH = 0.8    # of the arm's length, in front of the shoulder: a punch
FLOOR_REACH_M = 0.45  # m above the lowest foot joint: the hand reaches down to the floor
JOG_MPS = 2.8        # m/s: slower runs are jogs
FAST_MPS = 3.4       # m/s: faster runs are quick
RUN_HOLD_S = 0.5     # s the speed of a run is held (the step's surge is not the pace)
NUMBERS = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
           "eleven", "twelve", "thirteen", "fourteen", "fifteen", "sixteen", "seventeen",
           "eighteen", "nineteen", "twenty")
NUMBER = ("no", "once", "twice", "three times", "four times", "five times", "six times",
          "seven times", "eight times", "nine times", "ten times")
ACTIONS = ("turn", "sidestep", "wave", "raise", "point", "clap", "punch", "squat", "pick up",
           "jump", "run", "free pose")
_WRISTS, _SHOULDERS, _HEAD = (20, 21), (16, 17), 15
_SIDE = ("left", "right")


def number_word(n: int) -> str:
    return NUMBERS[n] if 0 <= n < len(NUMBERS) else f"{n}"


def times_word(n: int) -> str:
    return NUMBER[n] if 0 <= n < len(NUMBER) else f"{n} times"


def _runs(mask: np.ndarray, min_len: int = 1) -> int:
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return int(sum(b - a >= min_len for a, b in zip(edges[::2], edges[1::2], strict=True)))


def _across(j: np.ndarray, v: np.ndarray) -> tuple[float, float]:
    """(forward, left) components of the ground vector `v` `(2,)` in the first frame's facing."""
    f0 = facing(j[:1])[0]
    return float(f0 @ v), float(f0[0] * v[1] - f0[1] * v[0])


def _raised(j: np.ndarray) -> list[int]:
    return [s for s in (0, 1)
            if (j[:, _WRISTS[s], 2] - j[:, _SHOULDERS[s], 2]).max() > UP_M]


def _arm_length(j: np.ndarray, s: int) -> float:
    sh, el, wr = _SHOULDERS[s], 18 + s, _WRISTS[s]
    return float(np.linalg.norm(j[0, el] - j[0, sh]) + np.linalg.norm(j[0, wr] - j[0, el]))


def _turn(j: np.ndarray, fps: float) -> str:
    turn = heading_turn(j)
    if abs(turn) > 135:
        return "turns around in place"
    return f"turns {'left' if turn > 0 else 'right'} in place"


def _sidestep(j: np.ndarray, fps: float) -> str:
    _, left = _across(j, j[-1, 0, :2] - j[0, 0, :2])
    return f"steps sideways to the {'left' if left > 0 else 'right'}"


def _wave(j: np.ndarray, fps: float) -> str:
    up = _raised(j)
    if len(up) == 2:
        return "waves both hands over the head"
    return f"waves the {_SIDE[up[0]] if up else 'right'} hand"


def _raise(j: np.ndarray, fps: float) -> str:
    up = _raised(j)
    if len(up) == 2:
        return "raises both arms above the head"
    return f"reaches up with the {_SIDE[up[0]] if up else 'right'} hand"


def _point(j: np.ndarray, fps: float) -> str:
    # horizontal reach: a hanging arm is as long as a pointing one, but not as far out
    ext = [np.linalg.norm(j[:, _WRISTS[s], :2] - j[:, _SHOULDERS[s], :2], axis=-1)
           for s in (0, 1)]
    s = int(np.argmax([e.max() for e in ext]))
    k = int(np.argmax(ext[s]))
    fwd, left = _across(j, j[k, _WRISTS[s], :2] - j[k, _SHOULDERS[s], :2])
    way = ("forward" if fwd >= abs(left) else "to the left" if left > 0 else "to the right")
    return f"points {way} with the {_SIDE[s]} hand"


def _clap(j: np.ndarray, fps: float) -> str:
    n = _runs(np.linalg.norm(j[:, 20] - j[:, 21], axis=-1) < CLAP_M)
    return f"claps {times_word(n)}" if n else "brings the hands together"


def _punch(j: np.ndarray, fps: float) -> str:
    f0 = facing(j[:1])[0]
    counts = []
    for s in (0, 1):
        ahead = (j[:, _WRISTS[s], :2] - j[:, _SHOULDERS[s], :2]) @ f0
        counts.append(_runs(ahead > PUNCH_REACH * _arm_length(j, s)))
    if counts[0] and counts[1]:
        return f"throws {number_word(sum(counts))} punches"
    s = int(np.argmax(counts))
    return f"punches {times_word(counts[s])} with the {_SIDE[s]} fist"


def _crouch(j: np.ndarray, fps: float) -> str:
    floor = float(j[:, [7, 8, 10, 11], 2].min())
    if (j[:, list(_WRISTS), 2] - floor).min() < FLOOR_REACH_M:
        return "bends down and picks something up from the floor"
    return "squats down and stands back up"


def _jump(j: np.ndarray, fps: float) -> str:
    n = max(count_hops(j, fps), 1)
    fwd, _ = _across(j, j[-1, 0, :2] - j[0, 0, :2])
    if fwd > 0.3:
        return "jumps forward" if n == 1 else f"jumps forward {times_word(n)}"
    return f"jumps {times_word(n)} on the spot"


def _run(j: np.ndarray, fps: float) -> str:
    xy = j[:, 0, :2]
    n = max(1, int(round(RUN_HOLD_S * fps)))
    if len(xy) <= n:
        return "runs forward"
    pace = float((np.linalg.norm(xy[n:] - xy[:-n], axis=-1) * fps / n).max())
    fwd, _ = _across(j, xy[-1] - xy[0])
    way = "backwards" if fwd < 0 else "forward"
    if pace < JOG_MPS:
        return f"jogs {way}"
    return f"runs {way} quickly" if pace >= FAST_MPS else f"runs {way}"


def _free(j: np.ndarray, fps: float) -> str:
    # the wrists' travel about the shoulders says how much the arms moved; the drawn key poses
    # always move both, so the clause names both unless one hardly moved (under 0.3 m)
    travel = [float(np.linalg.norm(np.diff(j[:, w] - j[:, s], axis=0), axis=-1).sum())
              for w, s in zip(_WRISTS, _SHOULDERS, strict=True)]
    if min(travel) >= 0.3:
        return "moves both arms around"
    return f"moves the {_SIDE[int(np.argmax(travel))]} arm around"


_CLAUSES = {"turn": _turn, "sidestep": _sidestep, "wave": _wave, "raise": _raise,
            "point": _point, "clap": _clap, "punch": _punch, "squat": _crouch,
            "pick up": _crouch, "jump": _jump, "run": _run, "free pose": _free}


def action_clause(action: str, joints: np.ndarray, fps: float) -> str:
    """The clause for a segment of `action` (one of `ACTIONS`) with joints `(T, 22, 3)`."""
    if action not in _CLAUSES:
        raise ValueError(f"action_clause: unknown action {action!r}; expected one of {ACTIONS}")
    return _CLAUSES[action](np.asarray(joints, np.float64), float(fps))


__all__ = ["ACTIONS", "NUMBERS", "action_clause", "number_word", "times_word"]
