"""What is measured per case: HUMANISE's figures on a protocol's scene points, and APD.

Protocols (`PROTOCOLS`):
- afford_motion: 8192 points of afford-motion's 4 m crop around the ground-truth pelvis path
  (the same points for the generated motion and the Real one), contact when some point lies
  within 0.05 m of the skin, 1 sample per case;
- humanise: 32,768 points of the whole scene, contact when some point is inside the body
  (HUMANISE's sdf > 0), 10 samples per case.
Every case reports both contact figures (`contact_005` and `contact_000`) whatever the protocol;
`contact` is the protocol's. The other figures (`hsi.scoring.scorer.score`): goal distance at
the anchor frame, non-collision, floor penetration, foot skating (m/s of planted feet). A
target with no point among the protocol's points is measured on its own surface instead.

APD (average pairwise distance, the diversity figure of HUMANISE and afford-motion): for the
k samples of one case (cut to the shortest), the mean over sample pairs of the mean over frames
and joints of the joint distance, in metres (afford-motion's k = 20).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Protocol:
    name: str
    points: str            # "crop" | "scene"
    num_points: int
    contact: float         # the protocol's contact threshold (m)
    samples: int


PROTOCOLS = {"afford_motion": Protocol("afford_motion", "crop", 8192, 0.05, 1),
             "humanise": Protocol("humanise", "scene", 32768, 0.0, 10)}


def case_points(scene: Any, gt_joints: np.ndarray, protocol: Protocol, seed: int) -> Any:
    """The protocol's scene points in the scene frame (`scenes.points.ScenePoints`)."""
    if protocol.points == "scene":
        return scene.points(protocol.num_points, seed=seed)
    from scenes.crop import CropWarning, apply_transform, crop_scene, invert

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CropWarning)
        crop, matrix = crop_scene(scene, np.asarray(gt_joints)[:, 0, :2],
                                  num_points=protocol.num_points, seed=seed)
    back = invert(matrix)
    from dataclasses import replace

    return replace(crop, xyz=apply_transform(back, crop.xyz.astype(np.float64)).astype(
        np.float32))


def figures(joints: np.ndarray, fps: float, points: Any, target_id: int | None, action: str,
            scene: Any, protocol: Protocol) -> dict[str, float]:
    """The per-motion figures of the module docstring (scene frame joints `(T, 22, 3)`)."""
    from hsi.scoring.scorer import ScoreConfig, contact_and_collision, score

    mask = None if target_id is None else points.instance == target_id
    if mask is not None and not mask.any():
        mask = None
    out = score(joints, points, mask, action, ScoreConfig(contact_threshold=protocol.contact),
                scene=scene, fps=fps)
    j = np.asarray(joints, np.float64)
    if target_id is not None and mask is None:
        out["goal_distance"] = _goal_on_surface(j, scene, int(target_id), action)
    out["contact_005"] = contact_and_collision(j, points.xyz, 0.05)[0]
    out["contact_000"] = contact_and_collision(j, points.xyz, 0.0)[0]
    return {k: float(v) for k, v in out.items()}


def _goal_on_surface(joints: np.ndarray, scene: Any, target_id: int, action: str) -> float:
    """Goal distance to a target none of the protocol's points fell on (a small object, or one
    at the crop's edge): to 4096 points sampled on its own surface (seed 0), so every case of
    every row has a goal distance."""
    import trimesh

    from hsi.scoring.scorer import anchor_frame, goal_distance

    mesh = scene.instance_mesh(target_id)
    if len(mesh.faces) == 0:
        return float("nan")
    xyz, _ = trimesh.sample.sample_surface(mesh, 4096, seed=0)
    return goal_distance(joints, np.asarray(xyz, np.float64), anchor_frame(action, len(joints)))


def apd(samples: list[np.ndarray]) -> float:
    """Average pairwise distance (m) of a case's samples `(T_i, 22, 3)` (module docstring);
    NaN for fewer than 2."""
    if len(samples) < 2:
        return float("nan")
    t = min(len(s) for s in samples)
    x = np.stack([np.asarray(s[:t], np.float64) for s in samples])       # (k, T, 22, 3)
    d = [np.linalg.norm(x[a] - x[b], axis=-1).mean() for a in range(len(x))
         for b in range(a + 1, len(x))]
    return float(np.mean(d))
