"""The foot fit: after sampling, the ids of the generated scales are fitted through the
frozen decoder (`msq.tasks.token_fit.fit_ids`) so that the decoded motion's planted feet stay
still, its lowest foot keeps the ground it had, its root follows a path (trajectory control:
the asked one; text-to-motion: the path it was sampled with) and its pose stays near what was
sampled.

Why in the tokens and not only after them: the foot cleanup (`msq.foot_cleanup`) pins feet
with IK, but a body that slides with both feet down is left sliding unless the path moves.
The decoder learned how legs move with the root, so ids moved a little (a few centimetres of
pose) decode to steps that carry the body, with the path kept.

The loss, on raw h3d263 features `(T, 263)` (joints by `token_fit.joints_from_features`,
canonical y-up, metres), with the weights of `FootFitWeights`:
- path: mean distance of the root from `goal (K, 3)` over the first K frames;
- pose: mean distance of every joint, relative to its frame's pelvis, from the sampled one;
- skate: mean horizontal speed (m/s) of the foot joints (`msq.skeleton.FEET`) over each frame
  step, weighted by how planted the foot is at both ends: a sigmoid of its height above the
  floor around `FOOT_FIT_HEIGHT` (the skating metric's contact height), `FOOT_FIT_SOFTNESS` wide;
  the floor is the lowest foot height of the sampled motion;
- ground: mean over frames of how far the lowest foot rises above max(where the sampled
  motion's lowest foot was, `FOOT_FIT_ALLOWANCE`): a fit that hid skating by lifting both feet
  would pay for it here (the airborne share, `msq.metrics.airborne`, is measured too).

    ids = fit_feet_ids(gen.tokenizer, ids, frames, goal=None, iters=60).ids
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor

from msq.skeleton import FEET
from msq.task_configs import (
    FOOT_FIT_ALLOWANCE,
    FOOT_FIT_HEIGHT,
    FOOT_FIT_ITERS,
    FOOT_FIT_SOFTNESS,
    FootFitWeights,
)
from msq.tasks.token_fit import (
    check_path,
    fit_ids,
    fit_tensor,
    joints_from_features,
    root_path,
)

if TYPE_CHECKING:
    from msq.tokenizer import MSQTokenizer


@dataclass(frozen=True)
class FootFit:
    """The fitted ids per scale `(1, n_s_max)`, the loss of the sampled ids and of the fitted
    ones, and what the fit changed: the mean pelvis-relative joint change (mm) and the root's
    mean distance from the goal before and after (cm)."""

    ids: list[Tensor]
    loss_before: float
    loss_after: float
    pose_change_mm: float
    path_error_cm: tuple[float, float]

    def meta(self, iters: int) -> dict[str, float | int | list[float]]:
        """The JSON-friendly summary a motion carries in `meta["foot_fit"]`."""
        return {"iters": iters, "loss": [self.loss_before, self.loss_after],
                "pose_change_mm": self.pose_change_mm, "path_error_cm": list(self.path_error_cm)}


def _relative(joints: Tensor) -> Tensor:
    return joints - joints[:, :1]


def foot_heights(joints: Tensor) -> Tensor:
    """Joints `(T, 22, 3)` y-up -> the heights `(T, 4)` of the foot joints `FEET`."""
    return joints[:, list(FEET), 1]


def foot_fit_loss(sampled: Tensor, goal: Tensor, weights: FootFitWeights, fps: float,
                  where: Any | None = None) -> Callable[[Tensor], Tensor]:
    """The loss above on raw features `(T, D)`, for the sampled raw features `sampled (T, D)`
    and the root path `goal (K, 3)` (K <= T, canonical y-up). `where` `(T,)` bool: the frames
    the skate and ground terms read (None = all; inpainting: the generated ones, since the
    output carries the kept frames as given)."""
    sampled = fit_tensor(sampled, sampled.device)
    goal = fit_tensor(goal, sampled.device)
    with torch.inference_mode(False):
        on = torch.ones(len(sampled), dtype=torch.bool) if where is None else (
            torch.as_tensor(np.asarray(where.detach().cpu() if isinstance(where, Tensor)
                                       else where)))
        if on.dtype != torch.bool:
            raise ValueError(f"where: expected a (T,) bool mask of the frames to read, got "
                             f"dtype {on.dtype}")
        on = on.to(sampled.device)
        steps = (on[1:] & on[:-1]).to(sampled.dtype)[:, None]                     # (T-1, 1)
        frames = on.to(sampled.dtype)
        if len(on) != len(sampled):
            raise ValueError(f"where: {len(on)} frames for a motion of {len(sampled)}")
        joints = joints_from_features(sampled)
        rel = _relative(joints)
        heights = foot_heights(joints)
        floor = heights.min()
        allowed = (heights.min(dim=1).values - floor).clamp_min(FOOT_FIT_ALLOWANCE)   # (T,)

    def loss(raw: Tensor) -> Tensor:
        j = joints_from_features(raw)
        path = (root_path(raw)[: len(goal)] - goal).norm(dim=-1).mean()
        pose = (_relative(j) - rel).norm(dim=-1).mean()
        feet = j[:, list(FEET)]                                                    # (T, 4, 3)
        h = feet[..., 1] - floor
        planted = torch.sigmoid((FOOT_FIT_HEIGHT - h) / FOOT_FIT_SOFTNESS)
        speed = (feet[1:, :, [0, 2]] - feet[:-1, :, [0, 2]]).norm(dim=-1) * fps   # (T-1, 4)
        skate = (planted[1:] * planted[:-1] * speed * steps).sum() / (
            steps.sum() * speed.shape[1]).clamp_min(1.0)
        ground = (torch.relu(h.min(dim=1).values - allowed) * frames).sum() / (
            frames.sum().clamp_min(1.0))
        return (weights.path * path + weights.pose * pose + weights.skate * skate
                + weights.ground * ground)

    return loss


def fit_feet_ids(tokenizer: MSQTokenizer, ids: Sequence[Tensor], frames: int, *,
                 goal: Tensor | None = None, fixed_scales: Sequence[int] = (),
                 iters: int = FOOT_FIT_ITERS, lr: float = 0.2,
                 weights: FootFitWeights | None = None) -> FootFit:
    """Ids per scale `(1, n_s_max)` of one motion of `frames` frames -> `FootFit`: the ids of
    every scale not in `fixed_scales` fitted `iters` Adam steps (`token_fit.fit_ids`) to the
    loss above. `goal` `(K, 3)`: the root path to follow (canonical y-up; None = the sampled
    motion's own path, which the fit then keeps)."""
    tok = tokenizer
    weights = weights or FootFitWeights()
    ids = [i.cpu() for i in ids]
    with torch.no_grad():
        sampled = tok.decode([i.to(tok.mean.device) for i in ids],
                             lengths=[frames])[0, :frames].float()
    goal = root_path(sampled).detach() if goal is None else fit_tensor(goal, sampled.device)
    check_path(goal, frames, "goal")
    movable = [torch.zeros_like(i, dtype=torch.bool) if s in fixed_scales else i >= 0
               for s, i in enumerate(ids)]
    fit = fit_ids(tok, ids, movable, frames, foot_fit_loss(sampled, goal, weights, tok.fps),
                  iters, lr)
    with torch.no_grad():
        out = tok.decode([i.to(tok.mean.device) for i in fit.ids], lengths=[frames])[0, :frames]
        change = (_relative(joints_from_features(out.float()))
                  - _relative(joints_from_features(sampled))).norm(dim=-1).mean()
        before = (root_path(sampled)[: len(goal)] - goal).norm(dim=-1).mean()
        after = (root_path(out.float())[: len(goal)] - goal).norm(dim=-1).mean()
    return FootFit(ids=fit.ids, loss_before=fit.first_loss, loss_after=fit.best_loss,
                   pose_change_mm=float(change) * 1000.0,
                   path_error_cm=(float(before) * 100.0, float(after) * 100.0))


def fit_feet_batch(tokenizer: MSQTokenizer, ids: Sequence[Tensor], frames: Sequence[int], *,
                   goal: Tensor | None = None, fixed_scales: Sequence[int] = (),
                   iters: int = FOOT_FIT_ITERS, weights: FootFitWeights | None = None
                   ) -> tuple[list[Tensor], list[FootFit]]:
    """`fit_feet_ids` on each motion of a batch: ids per scale `(B, n_s_max)` and frames per
    motion -> (the fitted ids, same shapes; one `FootFit` per motion). `goal` is shared by
    every motion (trajectory control's asked path)."""
    if len(frames) != ids[0].shape[0]:
        raise ValueError(f"frames: {len(frames)} lengths for a batch of {ids[0].shape[0]} "
                         "motions; expected one per motion")
    out = [i.clone().cpu() for i in ids]
    found = []
    for b, n in enumerate(frames):
        one = fit_feet_ids(tokenizer, [i[b:b + 1] for i in out], int(n), goal=goal,
                           fixed_scales=fixed_scales, iters=iters, weights=weights)
        for s, i in enumerate(one.ids):
            out[s][b, : i.shape[1]] = i[0]
        found.append(one)
    return out, found
