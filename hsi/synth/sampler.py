"""The per-scene sampler of `hsi synth` (`sample_scene`): attempts at one prepared scene until
`per_scene` samples are accepted or `per_scene * attempts` attempts are spent.

An attempt draws an action (favouring those behind their share of the accepted ones), a target it
affords that a referring expression singles out (`hsi.synth.relations.references`), a body
(`BodyShape.sample`) and a motion (`synth_walk` on a canonical path, or `synth_sit_down` /
`synth_stand_up` / `synth_lie_down` on the target's support), checks it
(`hsi.synth.quality.check_motion`), places it by HUMANISE's rule (`align_motion`: anchor frame,
collision checks, `hsi.scoring.scorer` non-collision and contact) and words it
(`hsi.synth.language.instruction`). A target that keeps failing (a chair pushed under its table)
is given up for the scene (`drop_after`, `min_success`).

Determinism: every draw of an attempt comes from `sample_rng(seed, scene, attempt)` (a numpy
SeedSequence, platform independent). Writing the samples is the caller's (`hsi.synth.dataset`).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from hsi.synth.config import SynthConfig


def sample_rng(seed: int, index: int, attempt: int) -> np.random.Generator:
    """The generator of attempt `attempt` at a sample of scene `index` (every draw of it)."""
    return np.random.default_rng([seed, index, attempt, 2])


@dataclass
class _Target:
    instance_id: int
    support: Any | None  # hsi.synth.supports.Support for sit / stand up / lie
    tries: int = 0
    wins: int = 0


def _synth_motion(action: str, target: _Target, scene: Any, rng: np.random.Generator,
                  cfg: SynthConfig) -> Any:
    """A motion for `action` (ValueError when the synthesis cannot do it for this body)."""
    from hsi.synth.parametric_body import BodyShape

    shape = BodyShape.sample(rng)
    if action == "walk":
        from hsi.synth.walk import synth_walk

        first = rng.uniform(*cfg.walk_length)
        bend = math.radians(rng.uniform(-cfg.walk_turn_deg, cfg.walk_turn_deg))
        split = rng.uniform(0.4, 1.0)  # a share of the length walked straight, then a turn
        corner = np.array([first * split, 0.0])
        end = corner + first * (1 - split) * np.array([math.cos(bend), math.sin(bend)])
        path = np.stack([np.zeros(2), corner, end]) if split < 0.98 else np.stack([[0, 0], end])
        return synth_walk(path, shape, rng)
    sup = target.support
    if action == "lie":
        from hsi.synth.lie import synth_lie_down

        return synth_lie_down(sup, shape, rng)
    from hsi.synth.sequence import armrest_height
    from hsi.synth.sit import synth_sit_down, synth_stand_up

    kw = {"armrest_height": armrest_height(scene, target.instance_id)}
    if action == "stand up":
        return synth_stand_up(sup, shape, rng, **kw)
    start = {}
    if rng.random() < cfg.turn_in_probability:  # come in facing the seat, turn and sit
        start = {"start_xy": sup.centre + sup.facing * (sup.half[1] + rng.uniform(0.35, 0.6)),
                 "start_yaw": math.atan2(sup.facing[0], -sup.facing[1])}
    return synth_sit_down(sup, shape, rng, **start, **kw)


def _targets(ctx: Any, action: str, referable: dict[int, bool]) -> list[_Target]:
    """The targets `action` affords in the prepared scene that some reference singles out
    (`referable` caches that per instance: `references` is the slow part)."""
    from hsi.synth.relations import STRUCTURE, references

    scene = ctx.scene
    if action == "walk":
        found = [_Target(i.id, None) for i in scene.instances if i.nyu40 not in STRUCTURE]
    else:
        kind = "lie" if action == "lie" else "sit"
        found = [_Target(s.instance_id, s) for s in ctx.supports if s.action == kind]
    for t in found:
        if t.instance_id not in referable:
            try:
                referable[t.instance_id] = bool(references(scene, t.instance_id))
            except KeyError:  # not an object relations know (structure)
                referable[t.instance_id] = False
    return [t for t in found if referable[t.instance_id]]


def _quality_ok(motion: Any) -> bool:
    from hsi.synth.quality import check_motion

    feet = motion.meta.get("foot_heights")
    kw = {"foot_heights": tuple(feet)} if feet else {}
    return check_motion(motion.joints, motion.fps, **kw).passed


def _live(pool: list[_Target], cfg: SynthConfig) -> list[_Target]:
    """Targets still worth trying: fewer than `drop_after` tries, or a success rate of at least
    `min_success` (a chair under its table fails every time; a tight one now and then)."""
    return [t for t in pool if t.tries < cfg.drop_after or t.wins >= cfg.min_success * t.tries]


def _attempt(action: str, pool: list[_Target], ctx: Any, rng: np.random.Generator,
             cfg: SynthConfig, align_cfg: Any, reasons: Counter) -> tuple | None:
    """One try at a sample: (placement, instruction) or None (the reason counted)."""
    from hsi.synth.align import align_motion
    from hsi.synth.language import instruction

    live = _live(pool, cfg)
    target = live[int(rng.integers(len(live)))]
    target.tries += 1
    try:
        motion = _synth_motion(action, target, ctx.scene, rng, cfg)
    except ValueError:
        reasons["synthesis"] += 1
        return None
    if cfg.quality_check and not _quality_ok(motion):
        reasons["quality"] += 1
        return None
    goal = target.support if target.support is not None else target.instance_id
    placement = align_motion(motion, action, ctx, rng, target=goal, config=align_cfg,
                             reasons=reasons)
    if placement is None:
        return None
    words = instruction(ctx.scene, action, placement.target_id, rng)
    if words is None:
        reasons["no unique reference"] += 1
        return None
    target.wins += 1
    return placement, words


def sample_scene(cfg: SynthConfig, index: int, ctx: Any, align_cfg: Any, actions: Sequence[str],
                 accept: Callable[[int, Any, Any], dict[str, Any]]
                 ) -> tuple[list[dict[str, Any]], Counter, dict[str, int], int]:
    """The samples of scene `index` (prepared as `ctx` by `hsi.synth.align.prepare_scene`) for
    `actions` (canonical names, in `cfg.actions` order): `accept(k, placement, instruction)`
    stores the k-th accepted one and returns its row. Returns (rows, rejection reasons, accepted
    per action, attempts used)."""
    weights = np.asarray(cfg.weights or [1.0] * len(actions), float)
    referable: dict[int, bool] = {}
    pools = {a: _targets(ctx, a, referable) for a in sorted(set(actions))}
    rows, reasons, counts = [], Counter(), np.zeros(len(actions))
    share, used = weights / weights.sum(), 0
    for attempt in range(cfg.per_scene * cfg.attempts):
        if len(rows) == cfg.per_scene:
            break
        alive = np.array([bool(_live(pools[a], cfg)) for a in actions]) & (weights > 0)
        if not alive.any():
            reasons["targets exhausted"] += 1
            break
        # a random action, favouring those behind their share so the mix stays as asked when
        # one action fails more often (a failing one never takes over: it is only favoured)
        rng, used = sample_rng(cfg.seed, index, attempt), used + 1
        p = share * alive * (1.0 + np.maximum(share * (len(rows) + 1) - counts, 0.0))
        a = int(rng.choice(len(actions), p=p / p.sum()))
        found = _attempt(actions[a], pools[actions[a]], ctx, rng, cfg, align_cfg, reasons)
        if found is not None:
            rows.append(accept(len(rows), *found))
            counts[a] += 1
    per_action = {act: int(n) for act, n in zip(actions, counts, strict=True) if n}
    return rows, reasons, per_action, used


__all__ = ["sample_rng", "sample_scene"]
