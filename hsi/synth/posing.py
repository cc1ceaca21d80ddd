"""Posing helpers shared by the sit, lie and sequence synthesis.

- `to_support`: any of the project's support descriptions as one `hsi.synth.supports.Support`.
- `fit_pelvis_height`: lowers a pelvis track where the legs could not reach their ankle targets
  (so planted feet never miss their targets, which would make them slide).
- `solve_spine_flex`: the spine bend that gives a wanted trunk lean (pelvis -> neck from
  vertical), since the lean is not simply the sum of the joint angles on a curved spine.
- `step_turn`: turning on the spot (and shuffling up to ~0.5 m) with alternating steps, each
  foot planted exactly while the other swings.
- `to_motion`: assembled joints as a `Motion` with the foot heights the quality check needs.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d, minimum_filter1d

from hsi.synth.keys import ramp, smoothstep
from hsi.synth.parametric_body import (
    BodyShape,
    PoseTracks,
    assemble,
    forward_of,
    hip_positions,
    max_pelvis_height,
)
from hsi.synth.supports import Support, from_corners
from msq.motion import Motion
from msq.rotation import wrap_angle

KNEE_FIT = math.radians(11.0)  # least knee bend of a planted leg (a leg never locks straight)
KNEE_STAND = math.radians(16.0)  # knee bend of a relaxed stand before sitting down


# -- supports -------------------------------------------------------------------------------------
def to_support(obj: Any, action: str | None = None, *, xy: tuple[float, float] = (0.0, 0.0),
               yaw: float = 0.0) -> Support:
    """A `Support` from: a `Support` (returned as is); a scene-meta support record (a mapping
    with "corners" `(4, 2)`, "height", "facing", as `scene.meta["objects"][id]["supports"]`);
    or an object-frame surface (`scenes.furniture.Support` or a mapping with "rect" (xmin, ymin,
    xmax, ymax) and "height"), placed at `xy` with `yaw` (radians; the object's front, +y in
    its frame, becomes the facing). `action` overrides the record's."""
    if isinstance(obj, Support):
        return obj
    rec = dict(obj) if isinstance(obj, Mapping) else {
        "action": getattr(obj, "action", "sit"), "height": obj.height, "rect": obj.rect}
    act = str(action or rec.get("action", "sit"))
    if "corners" in rec:
        corners = np.asarray(rec["corners"], float)[:, :2]
        v = np.asarray(rec["facing"], float)[:2]
    else:
        x0, y0, x1, y1 = (float(c) for c in rec["rect"])
        c, s = math.cos(yaw), math.sin(yaw)
        rot = np.array([[c, -s], [s, c]])
        corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]) @ rot.T + np.asarray(xy)
        v = rot @ np.array([0.0, 1.0])
    return from_corners(int(rec.get("instance_id", -1)), str(rec.get("label", "")), act,
                        float(rec["height"]), corners, v)


def support_record(sup: Support) -> dict[str, Any]:
    """JSON-friendly description of a support for `Motion.meta`."""
    return {"action": sup.action, "height": round(float(sup.height), 6),
            "corners": np.round(sup.corners(), 6).tolist(),
            "facing": np.round(sup.facing, 9).tolist(), "instance_id": int(sup.instance_id),
            "label": sup.label}


# -- legs and pelvis ---------------------------------------------------------------------------
def hip_offsets(shape: BodyShape, tracks: PoseTracks) -> np.ndarray:
    """World offsets `(T, 2, 3)` hip - pelvis (they depend only on the pelvis orientation)."""
    return hip_positions(shape, tracks) - tracks.pelvis[:, None]


def fit_pelvis_height(shape: BodyShape, tracks: PoseTracks, fps: float,
                      knee_min: float = KNEE_FIT) -> PoseTracks:
    """`tracks` with the pelvis lowered, smoothly, wherever a leg could not reach its ankle
    target with the knee bent at least `knee_min` radians (`body.max_pelvis_height`);
    unchanged where it can. The dip is an erosion (0.2 s) then a Gaussian (0.07 s), so it
    starts before and ends after the frames that need it; a final clip keeps it exact."""
    bound = max_pelvis_height(shape, tracks, np.full(tracks.num_frames, knee_min))
    z = tracks.pelvis[:, 2]
    excess = np.maximum(z - bound, 0.0)
    if excess.max() <= 0.0:
        return tracks
    k = max(3, int(round(0.2 * fps)) | 1)
    sigma = max(1.0, 0.07 * fps)
    dip = gaussian_filter1d(-minimum_filter1d(-excess, k, mode="nearest"), sigma, mode="nearest")
    pelvis = tracks.pelvis.copy()
    pelvis[:, 2] = np.minimum(z - dip, bound)
    return tracks.copy(pelvis=pelvis)


# -- trunk ----------------------------------------------------------------------------------------
def lean_of(shape: BodyShape, pelvis_pitch: float, spine_flex: np.ndarray,
            neck_flex: float = 0.0) -> np.ndarray:
    """Trunk leans `(K,)` (degrees, pelvis -> neck from vertical, + forward) of K poses with
    spine flexes `(K, 3)` (or one `(3,)`) at this pelvis pitch and neck flex."""
    flex = np.atleast_2d(np.asarray(spine_flex, float))
    k = len(flex)
    tr = PoseTracks.standing(shape, k).copy(
        pelvis_pitch=np.full(k, pelvis_pitch), neck_flex=np.full(k, neck_flex), spine_flex=flex)
    j = assemble(shape, tr).astype(np.float64)
    v = j[:, 12] - j[:, 0]
    return np.degrees(np.arctan2(v[:, 1], v[:, 2]))  # yaw 0 faces +y


_SCALES = np.linspace(-2.0, 3.0, 201)


def solve_spine_flex(shape: BodyShape, pelvis_pitch: float, lean_deg: float,
                     weights: tuple[float, float, float] = (0.3, 0.35, 0.35),
                     neck_flex: float = 0.0) -> np.ndarray:
    """Spine flex `(3,)` (radians, `weights` times one scale) giving trunk lean `lean_deg` at
    this pelvis pitch and neck flex (the neck bone ends at the neck joint, so it counts): the
    lean of a fine grid of scales in one batch, inverted by interpolation (< 0.05 degrees)."""
    w = np.asarray(weights, float)
    leans = lean_of(shape, pelvis_pitch, _SCALES[:, None] * w, neck_flex)
    if not (np.all(np.diff(leans) > 0) and leans[0] <= lean_deg <= leans[-1]):
        raise ValueError(f"trunk lean {lean_deg:.1f} deg is out of reach")
    return float(np.interp(lean_deg, leans, _SCALES)) * w


# -- stepping -------------------------------------------------------------------------------------
def stance_ankles(shape: BodyShape, xy: np.ndarray, yaw: float, width: float) -> np.ndarray:
    """Ankle targets `(2, 3)` (left, right) of a stance centred at `xy`, facing `yaw`."""
    right = forward_of(yaw - math.pi / 2)
    centre = np.array([xy[0], xy[1], shape.ankle_height])
    return np.stack([centre - right * width / 2, centre + right * width / 2])


def step_turn(shape: BodyShape, rng: np.random.Generator, fps: float, *, ankles0: np.ndarray,
              yaw0: float, ankles1: np.ndarray, yaw1: float, pelvis_z: float,
              foot_yaw0: np.ndarray | None = None, foot_yaw1: np.ndarray | None = None,
              duration: float | None = None, lift: float | None = None,
              lead: int | None = None) -> PoseTracks:
    """Standing tracks that turn the pelvis from yaw0 to yaw1 (as given: unwrap `yaw1` to pick
    the way round) and move the stance from `ankles0` `(2, 3)` to `ankles1` with 2 or 3
    alternating steps; each foot is planted exactly while it does not step. Feet point along
    `foot_yaw0` / `foot_yaw1` `(2,)` (default the pelvis yaws). Arms hang (standing). `lead`
    (0 left, 1 right) is the foot that steps first; default the one on the side of the turn."""
    turn = yaw1 - yaw0
    move = float(np.linalg.norm(ankles1.mean(0) - ankles0.mean(0)))
    if move > 0.8:
        raise ValueError(f"a step-turn cannot move the stance {move:.2f} m (at most 0.8 m): "
                         "walk there first")
    n_steps = 3 if abs(turn) > math.radians(100) or move > 0.25 else 2
    if duration is None:
        duration = (0.45 + 0.15 * rng.random()) * n_steps + 0.2
    t = np.arange(max(3, int(round(duration * fps)) + 1)) / fps
    w = ramp(t, 0.05 * duration, 0.95 * duration)
    tr = PoseTracks.standing(shape, len(t))
    c0, c1 = ankles0.mean(0)[:2], ankles1.mean(0)[:2]
    yaw = yaw0 + turn * w
    pelvis = np.zeros((len(t), 3))
    pelvis[:, :2] = c0 + (c1 - c0) * w[:, None] + forward_of(yaw)[:, :2] * 0.01
    pelvis[:, 2] = pelvis_z
    # the foot on the side of the turn opens first; with 3 steps it also closes
    first = (0 if turn > 0 else 1) if lead is None else int(lead)
    order = [first, 1 - first, first][:n_steps]
    span = 1.0 / n_steps
    fy0 = np.full(2, yaw0) if foot_yaw0 is None else np.asarray(foot_yaw0, float)
    fy1 = np.full(2, yaw1) if foot_yaw1 is None else np.asarray(foot_yaw1, float)
    fy1 = fy0 + wrap_angle(fy1 - fy0 - turn) + turn  # turn with the body
    feet = np.repeat(ankles0[None], len(t), axis=0).copy()
    foot_yaw = np.repeat(fy0[None], len(t), axis=0).copy()
    lift = float(rng.uniform(0.06, 0.09)) if lift is None else lift
    last = {0: (ankles0[0], fy0[0]), 1: (ankles0[1], fy0[1])}
    for k, foot in enumerate(order):
        a, b = (k + 0.06) * span * duration, (k + 0.94) * span * duration
        final = k >= n_steps - 2  # the last step of each foot lands on the end stance
        if final:
            target, target_yaw = ankles1[foot], fy1[foot]
        else:  # the stance halfway through the turn
            mid = 0.5 * (yaw0 + yaw1)
            target = stance_ankles(shape, 0.5 * (c0 + c1), mid,
                                   float(np.linalg.norm(ankles1[0] - ankles1[1])))[foot]
            target_yaw = 0.5 * (fy0[foot] + fy1[foot])
        s = np.clip((t - a) / (b - a), 0.0, 1.0)
        # the foot lifts and lands briskly (a quarter of the step each), so it never lingers
        # a few cm above the floor, and moves over the floor only while lifted
        go = smoothstep((s - 0.12) / 0.76)
        up = np.where(s < 0.5, smoothstep(s / 0.25), smoothstep((1.0 - s) / 0.25))
        src, src_yaw = last[foot]
        active = t >= a
        feet[active, foot] = src + (target - src) * go[active, None]
        feet[active, foot, 2] = src[2] + (target[2] - src[2]) * go[active] + lift * up[active]
        foot_yaw[active, foot] = src_yaw + (target_yaw - src_yaw) * go[active]
        last[foot] = (target, target_yaw)
    tr = tr.copy(pelvis=pelvis, pelvis_yaw=yaw, ankles=feet, foot_yaw=foot_yaw)
    return fit_pelvis_height(shape, tr, fps)


def stand_pelvis_height(shape: BodyShape, tracks: PoseTracks) -> float:
    """Pelvis z of a relaxed stand on `tracks`' first-frame ankles: knees bent `KNEE_STAND`,
    more than `KNEE_FIT`, so a fit never lowers a standing pelvis."""
    first = tracks.slice(0, 1)
    return float(max_pelvis_height(shape, first, np.array([KNEE_STAND]))[0])


# -- output ---------------------------------------------------------------------------------------
def to_motion(shape: BodyShape, tracks: PoseTracks, fps: float, text: str = "",
              meta: dict[str, Any] | None = None) -> Motion:
    """Assembled joints of `tracks` as a Motion; meta gets the foot heights and the shape."""
    info = {"foot_heights": [float(shape.ankle_height), float(shape.toe_height)],
            "stature": round(float(shape.stature), 4)}
    info.update(meta or {})
    return Motion(joints=assemble(shape, tracks), fps=fps, text=text, meta=info)
