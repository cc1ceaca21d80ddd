"""Built-in `sampler_hook` plugins: "rerank" (draw more, keep the best in the scene) and
"resample" (draw the colliding frames again). Each is a factory `(**options) -> hook`, one hook
per request (`hsi.plugin_types.SamplerHook`).

rerank (options: `n` candidates per motion wanted, default 8; `weights`): the generator draws
`num * n` candidates, the pipeline scores each in the scene with its scorer, and the hook keeps
the `num` of lowest cost

    cost = goal_distance (m) + w_contact (1 - contact) + w_collision (1 - non_collision)
           + w_skating foot_skating (m/s)

with weights (1.0, 20.0, 0.2) by default: a motion that misses its target by 10 cm costs 0.1;
one that leaves 0.5 % of the scene points inside the body for the whole clip, as much; one
that never touches the scene, 1.0. A NaN figure (no target: free text) counts 0. The report
gives every candidate's cost, the chosen ones, and the cost of the first candidate (what the
generator would have returned without the hook).

resample (options: `max_inside` scene points inside the body for a frame to count as colliding,
default 10; `margin_s` s around flagged frames, default 0.25; `rounds`, default 1): after the
first draw, the frames where more than `max_inside` scene points lie inside the body proxy are
redrawn through the sampler's redraw seat (every scale but the fixed pelvis tokens, with the
rest of the motion held). The report gives the colliding frames before and after each round.

footclean (options: any field of `msq.foot_cleanup.FootCleanupConfig`, defaults from
configs/cleanup/feet.yaml): after drawing, before scoring, each motion's planted feet are pinned
by leg IK (`msq.foot_cleanup`), with the height of the scene surface under each foot (the
scorer's `support_heights`: a floor, a seat, a step) as the support. The report gives each
motion's skating ratio before and after, its mean joint change and its pins; `lock_root` is
refused (it would move the planned path).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from hsi.registry import register

if TYPE_CHECKING:
    from hsi.plugin_types import Candidate, GenerationJob
    from msq.motion import Motion


class HookError(ValueError):
    """A hook option that is out of range."""


@dataclass
class Rerank:
    """The rerank hook (module docstring)."""

    n: int = 8
    weights: dict[str, float] = field(default_factory=lambda: {
        "contact": 1.0, "collision": 20.0, "skating": 0.2})
    name: str = "rerank"
    _report: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if int(self.n) < 1:
            raise HookError(f"rerank n={self.n}: expected at least 1 candidate per motion")
        unknown = set(self.weights) - {"contact", "collision", "skating"}
        if unknown:
            raise HookError(f"rerank weights {sorted(unknown)}: expected contact, collision, "
                            "skating")

    def samples(self, num: int) -> int:
        return int(num) * int(self.n)

    def frame_hook(self, job: GenerationJob) -> None:
        return None

    def cost(self, scores: dict[str, float]) -> float:
        def val(key: str) -> float:
            v = float(scores.get(key, math.nan))
            return 0.0 if math.isnan(v) else v

        w = {"contact": 1.0, "collision": 20.0, "skating": 0.2, **self.weights}
        return (val("goal_distance") + w["contact"] * (1.0 - val("contact") if "contact" in
                                                        scores else 0.0)
                + w["collision"] * (1.0 - val("non_collision") if "non_collision" in scores
                                    else 0.0)
                + w["skating"] * val("foot_skating"))

    def select(self, candidates: Sequence[Candidate], job: GenerationJob) -> list[int]:
        costs = [self.cost(c.scores) for c in candidates]
        order = [int(i) for i in np.argsort(costs, kind="stable")[: job.num]]
        self._report = {"candidates": len(candidates), "costs": [round(c, 4) for c in costs],
                        "chosen": order, "chosen_cost": [round(costs[i], 4) for i in order],
                        "first_cost": round(costs[0], 4),
                        "mean_cost": round(float(np.mean(costs)), 4)}
        return order

    def report(self) -> dict[str, Any]:
        return dict(self._report)


def colliding_frames(joints: np.ndarray, xyz: np.ndarray, max_inside: int) -> np.ndarray:
    """Bool `(T,)`: frames of joints `(T, 22, 3)` with more than `max_inside` of the points
    `(N, 3)` inside the body proxy."""
    from hsi.scoring.body_proxy import near_pairs

    frame, point, sd = near_pairs(joints, xyz, cutoff=0.0)
    inside = np.unique(frame[sd > 0] * len(xyz) + point[sd > 0]) // len(xyz)
    return np.bincount(inside, minlength=len(joints)) > max_inside


@dataclass
class Resample:
    """The resample hook (module docstring)."""

    max_inside: int = 10
    margin_s: float = 0.25
    rounds: int = 1
    name: str = "resample"
    _report: dict[str, Any] = field(default_factory=lambda: {"rounds": []})

    def __post_init__(self) -> None:
        if self.max_inside < 0 or self.margin_s < 0 or self.rounds < 1:
            raise HookError(f"resample options max_inside={self.max_inside}, margin_s="
                            f"{self.margin_s}, rounds={self.rounds}: expected >= 0, >= 0, >= 1")

    def samples(self, num: int) -> int:
        return int(num)

    def frame_hook(self, job: GenerationJob):
        xyz = np.asarray(job.points.xyz, np.float64)
        job.options.setdefault("redraw_rounds", self.rounds)

        def hook(motions: list[Motion], round_: int) -> list[np.ndarray | None] | None:
            flags = []
            for m in motions:
                bad = colliding_frames(m.joints, xyz, self.max_inside)
                grow = int(round(self.margin_s * m.fps))
                if grow and bad.any():
                    bad = np.convolve(bad, np.ones(2 * grow + 1), mode="same") > 0
                flags.append(bad)
            self._report["rounds"].append({"round": round_, "colliding_frames": [
                int(colliding_frames(m.joints, xyz, self.max_inside).sum()) for m in motions],
                "redrawn_frames": [int(f.sum()) for f in flags]})
            return flags if any(f.any() for f in flags) else None

        return hook

    def select(self, candidates: Sequence[Candidate], job: GenerationJob) -> list[int]:
        final = [int(colliding_frames(c.motion.joints, np.asarray(job.points.xyz),
                                      self.max_inside).sum()) for c in candidates]
        self._report["colliding_frames_final"] = final
        return list(range(min(job.num, len(candidates))))

    def report(self) -> dict[str, Any]:
        return dict(self._report)


class FootClean:
    """The footclean hook (module docstring)."""

    name = "footclean"

    def __init__(self, **options: Any) -> None:
        from msq.foot_cleanup import cleanup_config

        if options.get("lock_root"):
            raise HookError("footclean lock_root=true would move the whole body off the planned "
                            "path; the scene pipeline keeps the root")
        try:
            self.config = cleanup_config([f"{k}={v}" for k, v in options.items()])
        except ValueError as err:
            raise HookError(f"footclean options {options}: {err}") from None
        self._report: dict[str, Any] = {"motions": []}

    def samples(self, num: int) -> int:
        return int(num)

    def frame_hook(self, job: GenerationJob) -> None:
        return None

    def finish(self, motions: Sequence[Motion], job: GenerationJob) -> list[Motion]:
        from hsi.scoring.scorer import ScoreConfig, support_heights
        from msq.foot_cleanup import clean_motion
        from msq.skeleton import FEET

        query = getattr(job.scene, "light_query", None) or getattr(job.scene, "query", None)
        out = []
        for m in motions:
            support = support_heights(m.joints[:, list(FEET)], query,
                                      ScoreConfig().support_search)
            cleaned = clean_motion(m, support, self.config)
            r = cleaned.meta["foot_cleanup"]
            self._report["motions"].append({
                "skating_ratio": [round(r["skating_before"]["ratio"], 4),
                                  round(r["skating_after"]["ratio"], 4)],
                "mean_change_mm": round(r["mean_change_mm"], 2), "pins": sum(r["contacts"]),
                "lifted_frames": sum(r["lifted_frames"]),
                "airborne": [round(a, 4) for a in r["airborne"]], "note": r["note"]})
            out.append(cleaned)
        return out

    def select(self, candidates: Sequence[Candidate], job: GenerationJob) -> list[int]:
        return list(range(len(candidates)))

    def report(self) -> dict[str, Any]:
        return dict(self._report)


register("sampler_hook", "rerank", Rerank)
register("sampler_hook", "footclean", FootClean)
register("sampler_hook", "resample", Resample)
