"""HUMANISE / afford-motion figures of a motion in a scene, on the capsule body proxy
(`hsi.scoring.body_proxy`).

Definitions (DESIGN.md "Scoring"; body signed distance sd is positive inside the body):
- `goal_distance` (m): at the anchor frame (the first for "stand up", else the last), over the
  target object's points, |min(max sd, 0)|: 0 when the body touches the object, else the gap.
- `contact` (fraction of frames): frames where some scene point has sd > -contact_threshold
  (0.05 m by default; HUMANISE used 0, the "humanise" scorer).
- `non_collision` (fraction): per frame the fraction of scene points with sd <= 0 (not inside the
  body; HUMANISE's `sdf <= 0`), averaged over frames.
- `floor_penetration_max` / `_mean` (m): per frame the depth of the lowest foot joint (ankles,
  toe bases) below the surface that supports it, max and mean over frames (0 when above). The
  joints are the sole points here: the project's motions stand with the lowest foot joint on the
  floor (msq.io.load_bvh, HumanML3D), so a body standing on the floor scores 0; `sole_offset`
  lowers the sole below the joints (e.g. 0.045 for the bottom of the foot capsules).
- `foot_skating` (m/s): mean horizontal speed of the foot joints over the frame steps in which the
  joint is within `foot_contact_height` of its supporting surface at both ends (0 without any):
  the `speed` of `msq.metrics.foot_skating`, the project's one definition (whose `ratio` is the
  motion-task table's figure), given this scorer's supports and sole offset.
The supporting surface is `SceneQuery.floor_height` under each foot when a scene is given (the
highest surface at most `support_search` above the foot; z = 0 where there is none), else z = 0.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from hsi.registry import register
from hsi.scoring import body_proxy as body
from msq.metrics import foot_skating
from msq.skeleton import FEET

if TYPE_CHECKING:
    from scenes.points import ScenePoints
    from scenes.query import SceneQuery
    from scenes.scene import Scene

FIGURES = ("goal_distance", "contact", "non_collision", "floor_penetration_max",
           "floor_penetration_mean", "foot_skating")
UNITS = {"goal_distance": "m", "contact": "of frames", "non_collision": "of points",
         "floor_penetration_max": "m", "floor_penetration_mean": "m", "foot_skating": "m/s"}
_STAND_UP = re.compile(r"\b(stand|stands|standing|get|gets|getting)[\s_-]*up\b|\bstandup\b")


@dataclass
class ScoreConfig:
    """Options of `score` (also the fields of configs/score.yaml)."""

    _none_allowed = False  # the `hsi score` command's config leaves options to the scorer
    contact_threshold: float = 0.05   # m; a scene point within this of the skin is a contact
    foot_contact_height: float = 0.05  # m; a foot joint this close to its support is planted
    # m; surfaces higher than this above a foot do not carry it: small, so that a foot hanging
    # under a seat (feet off the floor, 74_12) is measured against the floor, not the seat above;
    # a foot sunk deeper into the floor still counts, through the z = 0 fallback
    support_search: float = 0.05
    sole_offset: float = 0.0          # m; the sole lies this far below the foot joints
    fps: float = 30.0                 # frame rate of a bare joints array (a Motion has its own)

    def __post_init__(self) -> None:
        for f in fields(ScoreConfig):  # not the command's extra fields
            value = getattr(self, f.name)
            if value is None and self._none_allowed:
                continue  # the command leaves it to the scorer
            if not np.isfinite(value) or value < 0 or (f.name == "fps" and value == 0):
                raise ValueError(f"score option {f.name} must be a finite number >= 0 "
                                 f"(fps > 0), got {value}")


def anchor_frame(action: str, num_frames: int) -> int:
    """0 for a stand-up action ("stand up", "stand_up", "get up", ...), else the last frame."""
    return 0 if _STAND_UP.search(action.lower()) else num_frames - 1


def goal_distance(joints: np.ndarray, target_xyz: np.ndarray, anchor: int) -> float:
    """|min(max sd, 0)| over target points `(M, 3)` at frame `anchor` of joints `(T, 22, 3)`."""
    if len(target_xyz) == 0:
        raise ValueError("goal distance: the target has no points in the scene sample")
    sd = body.signed_distance(joints[anchor:anchor + 1] if anchor >= 0 else joints[anchor:],
                              target_xyz)
    return float(abs(min(sd.max(), 0.0)))


def contact_and_collision(joints: np.ndarray, xyz: np.ndarray, threshold: float,
                          ) -> tuple[float, float]:
    """(contact, non_collision) of joints `(T, 22, 3)` against scene points `(N, 3)`."""
    n_frames, n_points = len(joints), len(xyz)
    if n_points == 0:
        raise ValueError("scene_points: no points")
    frame, point, sd = body.near_pairs(joints, xyz, cutoff=threshold)
    touching = np.bincount(frame[sd > -threshold], minlength=n_frames) > 0
    # a point inside two capsules appears twice: count (frame, point) pairs once
    inside = np.unique(frame[sd > 0] * n_points + point[sd > 0]) // n_points
    n_inside = np.bincount(inside, minlength=n_frames)
    return float(touching.mean()), float(1.0 - n_inside.mean() / n_points)


def support_heights(feet: np.ndarray, query: SceneQuery | None, search: float) -> np.ndarray:
    """Height `(T, F)` of the surface under foot joints `(T, F, 3)`: the highest surface at most
    `search` above each foot (scene floor z = 0 where none, or without a scene)."""
    if query is None:
        return np.zeros(feet.shape[:2])
    flat = feet.reshape(-1, 3)
    h = query.floor_height(flat[:, :2], max_z=flat[:, 2] + search, default=0.0)
    return h.reshape(feet.shape[:2])


def floor_penetration(feet: np.ndarray, support: np.ndarray, sole_offset: float,
                      ) -> tuple[float, float]:
    """(deepest, mean) over frames of the lowest foot joint's depth below its support."""
    depth = np.maximum(support - (feet[..., 2] - sole_offset), 0.0).max(axis=1)   # (T,)
    return float(depth.max()), float(depth.mean())


def score(joints: Any, scene_points: ScenePoints | np.ndarray,
          target_mask: np.ndarray | None = None, action: str = "",
          config: ScoreConfig | None = None, *, scene: Scene | SceneQuery | None = None,
          fps: float | None = None) -> dict[str, float]:
    """The figures of the module docstring for joints `(T, 22, 3)` (or a `Motion`) against scene
    points (`ScenePoints` or `(N, 3)`) in the same frame; `target_mask` `(N,)` bool marks the
    target object's points (None: goal_distance is NaN); `action` (or the whole text) picks the
    anchor frame. `scene` (a Scene or its SceneQuery, same frame) gives the supporting surfaces
    for the foot figures; `fps` overrides the Motion's or `config.fps`."""
    config = config or ScoreConfig()
    if hasattr(joints, "joints") and hasattr(joints, "fps"):   # a msq.motion.Motion
        fps = fps or joints.fps
        joints = joints.joints
    joints = body.check_joints(joints)
    fps = float(fps or config.fps)
    xyz = body.check_points(getattr(scene_points, "xyz", scene_points), "scene_points")
    out: dict[str, float] = {"goal_distance": float("nan")}
    if target_mask is not None:
        mask = np.asarray(target_mask)
        if mask.dtype != bool or mask.shape != (len(xyz),):
            raise ValueError(f"target_mask: expected a bool array of shape ({len(xyz)},), got "
                             f"{mask.dtype} {mask.shape}")
        out["goal_distance"] = goal_distance(joints, xyz[mask], anchor_frame(action, len(joints)))
    out["contact"], out["non_collision"] = contact_and_collision(
        joints, xyz, config.contact_threshold)
    # a Scene's light engine: scoring casts a few rays per frame (scenes.scene.Scene.light_query)
    query = getattr(scene, "light_query", None) or getattr(scene, "query", scene)
    feet = joints[:, list(FEET)]
    support = support_heights(feet, query, config.support_search)
    out["floor_penetration_max"], out["floor_penetration_mean"] = floor_penetration(
        feet, support, config.sole_offset)
    out["foot_skating"] = foot_skating(joints, fps, support, feet=FEET,
                                       height=config.foot_contact_height,
                                       sole_offset=config.sole_offset).speed
    return out


@register("scorer", "proxy")
def proxy_scorer(joints: Any, scene_points: Any, target_mask: np.ndarray | None = None,
                 action: str = "", *, scene: Any = None, fps: float | None = None,
                 **options: Any) -> dict[str, float]:
    """`score` with this project's defaults (contact within 0.05 m)."""
    return score(joints, scene_points, target_mask, action, ScoreConfig(**options),
                 scene=scene, fps=fps)


@register("scorer", "humanise")
def humanise_scorer(joints: Any, scene_points: Any, target_mask: np.ndarray | None = None,
                    action: str = "", *, scene: Any = None, fps: float | None = None,
                    **options: Any) -> dict[str, float]:
    """`score` with HUMANISE's contact rule: a scene point strictly inside the body."""
    options.setdefault("contact_threshold", 0.0)
    return score(joints, scene_points, target_mask, action, ScoreConfig(**options),
                 scene=scene, fps=fps)
