"""Physical facts of one motion, the quantities the prompt suite's checks read
(`msq.eval.prompts`). Every function takes joints `(T, 22, 3)` (metres, z-up; the floor is
estimated from the feet, so a canonical or a scene frame both work) and the frame rate.

    facts = measure(joints, fps)       # {"path_m": 3.1, "turn_deg": 12.0, ...}

- duration_s: T / fps.
- path_m: length of the pelvis' ground path, smoothed over `SMOOTH_S` (the sway of a step is
  not travel); displacement_m: start to end on the ground; speed_mps: path over duration.
- forward_m / sideways_m: the displacement along the body's initial facing (negative: moved
  backwards) and the size of its component across it.
- turn_deg: total heading change (the facing, perpendicular to the hip axis, unwrapped and
  smoothed; turning left then right adds up); net_turn_deg: |end - start| heading, 0-180.
- pelvis_start_m / pelvis_min_m / pelvis_max_m / pelvis_end_m: pelvis heights above the floor;
  pelvis_drop_m: start - min (sitting, crouching, lying); pelvis_gain_m: end - start (getting
  up).
- airborne_frames: frames with every foot joint more than `AIRBORNE_M` above the floor.
- hand_max_m: highest wrist above the floor; hands_above_head_frames: frames with a wrist
  above the head joint; hands_together_frames: frames with the wrists within `TOGETHER_M`;
  hand_travel_m: path length of the busier wrist relative to the pelvis (waving, punching).
The floor is the 2nd percentile over frames of the lowest foot joint.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d

from msq.metrics import facing
from msq.rotation import wrap_angle
from msq.skeleton import FEET, JOINT_INDEX

SMOOTH_S = 0.5       # s; window that removes the step's sway from the pelvis path and heading
AIRBORNE_M = 0.05    # m; every foot joint higher than this above the floor: in the air
TOGETHER_M = 0.15    # m; wrists closer than this: hands together

_PELVIS, _HEAD = JOINT_INDEX["pelvis"], JOINT_INDEX["head"]
_WRISTS = (JOINT_INDEX["l_wrist"], JOINT_INDEX["r_wrist"])

MEASURES = ("duration_s", "path_m", "displacement_m", "speed_mps", "forward_m", "sideways_m",
            "turn_deg", "net_turn_deg", "pelvis_start_m", "pelvis_min_m", "pelvis_max_m",
            "pelvis_end_m", "pelvis_drop_m", "pelvis_gain_m", "airborne_frames", "hand_max_m",
            "hands_above_head_frames", "hands_together_frames", "hand_travel_m")


def _smooth(x: np.ndarray, fps: float) -> np.ndarray:
    return uniform_filter1d(x, size=max(1, int(round(SMOOTH_S * fps))), axis=0, mode="nearest")


def measure(joints: np.ndarray, fps: float) -> dict[str, float]:
    """The facts of the module docstring for joints `(T, 22, 3)` at `fps`."""
    j = np.asarray(joints, np.float64)
    if j.ndim != 3 or j.shape[1:] != (22, 3) or len(j) < 2:
        raise ValueError(f"measure: joints must be (T >= 2, 22, 3), got {j.shape}")
    floor = float(np.percentile(j[:, list(FEET), 2].min(axis=1), 2))
    z = j[..., 2] - floor
    ground = _smooth(j[:, _PELVIS, :2], fps)
    path = float(np.linalg.norm(np.diff(ground, axis=0), axis=-1).sum())
    move = j[-1, _PELVIS, :2] - j[0, _PELVIS, :2]
    head = np.unwrap(facing(j))
    head = _smooth(head, fps)
    h0 = head[0]
    ahead = np.array([-np.sin(h0), np.cos(h0)])
    across = np.array([np.cos(h0), np.sin(h0)])
    pelvis = z[:, _PELVIS]
    wrists = j[:, list(_WRISTS)]
    rel = wrists - j[:, None, _PELVIS]
    duration = len(j) / fps
    net = abs(float(wrap_angle(head[-1] - head[0])))
    return {
        "duration_s": duration, "path_m": path,
        "displacement_m": float(np.linalg.norm(move)), "speed_mps": path / duration,
        "forward_m": float(move @ ahead), "sideways_m": float(abs(move @ across)),
        "turn_deg": float(np.degrees(np.abs(np.diff(head)).sum())),
        "net_turn_deg": float(np.degrees(net)),
        "pelvis_start_m": float(pelvis[0]), "pelvis_min_m": float(pelvis.min()),
        "pelvis_max_m": float(pelvis.max()), "pelvis_end_m": float(pelvis[-1]),
        "pelvis_drop_m": float(pelvis[0] - pelvis.min()),
        "pelvis_gain_m": float(pelvis[-1] - pelvis[0]),
        "airborne_frames": float((z[:, list(FEET)].min(axis=1) > AIRBORNE_M).sum()),
        "hand_max_m": float(z[:, list(_WRISTS)].max()),
        "hands_above_head_frames": float((wrists[..., 2].max(axis=1)
                                          > j[:, _HEAD, 2]).sum()),
        "hands_together_frames": float((np.linalg.norm(wrists[:, 0] - wrists[:, 1], axis=-1)
                                        < TOGETHER_M).sum()),
        "hand_travel_m": float(np.linalg.norm(np.diff(rel, axis=0), axis=-1).sum(0).max()),
    }
