"""Edit triplets in the MotionFix style: (source motion, target motion, edit text).

An `Edit` is a text with paraphrases ("walk faster", "speed up") tied to a change of synthesis
parameters (`ParamChange`: scale, add or set one named parameter). `make_triplet` runs a
synthesis function twice with the same seed, once on the parameters and once on the edited
ones, so the two motions differ only by the edit. The parameter spaces are those of the
procedural synthesis (`hsi.synth.walk.WalkStyle`; `hsi.synth.sit.SitPlan`; `hsi.synth.lie.LiePlan`),
plus two of this module's walk parameters, `left_arm_raise` / `right_arm_raise` (shoulder
flexion in radians held through the walk, for "keep the left arm raised"). `walk_recipe`,
`sit_recipe` and `lie_recipe` bind those modules into (synthesize, params) pairs; any other
synthesis works the same way through a callable `synthesize(params, rng) -> Motion` that draws
its randomness only from `rng`.

Why "bigger steps" is a cadence change: the walk's step length is speed / step rate, so at the
same speed a cadence 0.8 times as high gives steps 1.25 times as long.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from msq.motion import Motion


@dataclass(frozen=True)
class ParamChange:
    """`op` "scale" (multiply by `value`), "add" or "set" parameter `name`."""

    name: str
    op: str
    value: Any

    def apply(self, old: Any, strength: float = 1.0) -> Any:
        """The new value; `strength` scales the change (a scale's exponent, an add's amount)."""
        if self.op == "scale":
            return old * float(self.value) ** strength
        if self.op == "add":
            return old + float(self.value) * strength
        if self.op == "set":
            return self.value
        raise ValueError(f"unknown op {self.op!r} (scale, add, set)")


@dataclass(frozen=True)
class Edit:
    """One edit: `key`, the `action` whose synthesis it changes, `texts` (the first is the
    canonical one), the parameter `changes`, and the `opposite` edit's key (or None)."""

    key: str
    action: str
    texts: tuple[str, ...]
    changes: tuple[ParamChange, ...]
    opposite: str | None = None


def _e(key: str, action: str, texts: tuple[str, ...], *changes: tuple[str, str, Any],
       opposite: str | None = None) -> Edit:
    return Edit(key, action, texts, tuple(ParamChange(*c) for c in changes), opposite)


EDITS: dict[str, Edit] = {e.key: e for e in (
    _e("walk_faster", "walk", ("walk faster", "speed up", "walk more quickly"),
       ("speed", "scale", 1.35), opposite="walk_slower"),
    _e("walk_slower", "walk", ("walk slower", "slow down", "walk more slowly"),
       ("speed", "scale", 0.7), opposite="walk_faster"),
    _e("bigger_steps", "walk", ("take bigger steps", "take longer strides",
                                "lengthen your stride"),
       ("cadence_scale", "scale", 0.8), opposite="smaller_steps"),
    _e("smaller_steps", "walk", ("take smaller steps", "take shorter steps",
                                 "shorten your stride"),
       ("cadence_scale", "scale", 1.25), opposite="bigger_steps"),
    _e("swing_arms_more", "walk", ("swing your arms more", "swing the arms wider"),
       ("arm_swing", "scale", 1.8), opposite="swing_arms_less"),
    _e("swing_arms_less", "walk", ("swing your arms less", "keep your arms still"),
       ("arm_swing", "scale", 0.3), opposite="swing_arms_more"),
    _e("raise_left_arm", "walk", ("keep the left arm raised", "walk with the left arm up",
                                  "hold your left arm up"),
       ("left_arm_raise", "set", 2.4)),
    _e("raise_right_arm", "walk", ("keep the right arm raised", "walk with the right arm up",
                                   "hold your right arm up"),
       ("right_arm_raise", "set", 2.4)),
    _e("lean_forward", "walk", ("lean forward more", "walk bent forward"),
       ("trunk_lean", "add", 0.25), opposite="walk_upright"),
    _e("walk_upright", "walk", ("walk more upright", "stand up straighter as you walk"),
       ("trunk_lean", "set", 0.0), opposite="lean_forward"),
    _e("lift_feet", "walk", ("lift your feet higher", "step higher"),
       ("clearance", "scale", 2.0)),
    _e("sit_slower", "sit", ("sit down more slowly", "sit down slowly",
                             "lower yourself more slowly"),
       ("descent", "scale", 1.6), ("settle", "scale", 1.3), opposite="sit_faster"),
    _e("sit_faster", "sit", ("sit down faster", "sit down more quickly"),
       ("descent", "scale", 0.65), ("settle", "scale", 0.8), opposite="sit_slower"),
    _e("sit_lean_more", "sit", ("lean forward more as you sit down",),
       ("lean_descent", "add", 12.0)),
    _e("sit_upright", "sit", ("sit up straight", "sit more upright"),
       ("seated_lean", "set", 6.0), opposite="sit_hunched"),
    _e("sit_hunched", "sit", ("sit hunched forward", "slouch forward"),
       ("seated_lean", "set", 40.0), opposite="sit_upright"),
    _e("stand_slower", "stand up", ("stand up more slowly", "get up slowly"),
       ("rise_flex", "scale", 1.5), ("rise_ext", "scale", 1.5), opposite="stand_faster"),
    _e("stand_faster", "stand up", ("stand up faster", "get up more quickly"),
       ("rise_flex", "scale", 0.7), ("rise_ext", "scale", 0.65), opposite="stand_slower"),
    _e("stand_lean_more", "stand up", ("lean forward more when standing up",),
       ("lean_rise", "add", 12.0)),
    _e("lie_slower", "lie", ("lie down more slowly", "lie down slowly"),
       ("swing", "scale", 1.5), opposite="lie_faster"),
    _e("lie_faster", "lie", ("lie down faster", "lie down more quickly"),
       ("swing", "scale", 0.7), opposite="lie_slower"),
)}


def _get(params: Any, name: str) -> Any:
    return params[name] if isinstance(params, Mapping) else getattr(params, name)


def has_params(params: Any, edit: Edit) -> bool:
    """Whether `params` has every parameter `edit` changes."""
    names = _names(params)
    return all(c.name in names for c in edit.changes)


def apply_edit(params: Any, edit: Edit | str, strength: float = 1.0) -> Any:
    """`params` (a mapping or a dataclass) with `edit`'s changes, as a new object of the same
    kind; `KeyError` naming the missing parameter when the synthesis has no such knob."""
    edit = EDITS[edit] if isinstance(edit, str) else edit
    missing = [c.name for c in edit.changes if c.name not in _names(params)]
    if missing:
        raise KeyError(f"edit {edit.key!r} changes {missing}, which these parameters lack")
    new = {c.name: c.apply(_get(params, c.name), strength) for c in edit.changes}
    if isinstance(params, Mapping):
        return {**params, **new}
    return dataclasses.replace(params, **new)


def applicable(params: Any, action: str | None = None) -> list[Edit]:
    """The edits whose parameters `params` has (for `action` when given)."""
    return [e for e in EDITS.values() if (action is None or e.action == action)
            and has_params(params, e)]


@dataclass
class EditTriplet:
    """`source` and `target` motions, the edit `text`, the `edit` key and both parameter sets."""

    source: Motion
    target: Motion
    text: str
    edit: str
    source_params: Any
    target_params: Any


Synthesize = Callable[[Any, np.random.Generator], Motion]


def make_triplet(synthesize: Synthesize, params: Any, edit: Edit | str, seed: int,
                 rng: np.random.Generator | None = None, strength: float = 1.0) -> EditTriplet:
    """Synthesize with `params` and with `apply_edit(params, edit)`, both from
    `default_rng(seed)`; the text is a paraphrase drawn with `rng` (None: the first one)."""
    edit = EDITS[edit] if isinstance(edit, str) else edit
    target_params = apply_edit(params, edit, strength)
    source = synthesize(params, np.random.default_rng(seed))
    target = synthesize(target_params, np.random.default_rng(seed))
    text = edit.texts[int(rng.integers(len(edit.texts)))] if rng is not None else edit.texts[0]
    return EditTriplet(source, target, text, edit.key, params, target_params)


def random_triplet(synthesize: Synthesize, params: Any, action: str, rng: np.random.Generator,
                   ) -> EditTriplet:
    """A triplet of a random applicable edit for `action`, seeded from `rng`."""
    edits = applicable(params, action)
    if not edits:
        raise ValueError(f"no edit for {action!r} fits parameters {sorted(_names(params))}")
    edit = edits[int(rng.integers(len(edits)))]
    return make_triplet(synthesize, params, edit, int(rng.integers(2**31)), rng)


def _names(params: Any) -> list[str]:
    return list(params) if isinstance(params, Mapping) else \
        [f.name for f in dataclasses.fields(params)]


# -- recipes: the procedural synthesis as (synthesize, params) ------------------------------------
def walk_recipe(path_xy: np.ndarray, shape: Any, rng: np.random.Generator,
                ) -> tuple[Synthesize, dict[str, Any]]:
    """Walking along `path_xy` `(N, 2)` with `hsi.synth.walk`: params are the `WalkStyle`
    fields (sampled with `rng`) plus `left_arm_raise` / `right_arm_raise` (0: swinging)."""
    from hsi.synth.parametric_body import assemble
    from hsi.synth.walk import FPS, WalkStyle, walk_tracks

    names = {f.name for f in dataclasses.fields(WalkStyle)}
    params = {**dataclasses.asdict(WalkStyle.sample(rng, shape)), "left_arm_raise": 0.0,
              "right_arm_raise": 0.0}

    def synthesize(p: Mapping[str, Any], _rng: np.random.Generator) -> Motion:
        style = WalkStyle(**{k: v for k, v in p.items() if k in names})
        tracks, _ = walk_tracks(np.asarray(path_xy, float), shape, style, FPS)
        for side, key in ((0, "left_arm_raise"), (1, "right_arm_raise")):  # (left, right)
            if p.get(key):
                tracks.shoulder_flex[:, side] = p[key]
                tracks.elbow_flex[:, side] = 0.1
        meta = {"generator": "hsi.synth.walk", "action": "walk",
                "params": {k: float(v) for k, v in p.items()}}
        return Motion(assemble(shape, tracks), FPS, "", meta)

    return synthesize, params


def sit_recipe(support: Any, shape: Any, rng: np.random.Generator, action: str = "sit",
               ) -> tuple[Synthesize, dict[str, Any]]:
    """Sitting down on (or, `action` "stand up", standing up from) `support` with
    `hsi.synth.sit`: params are the `SitPlan` timing and lean fields of one seeded plan."""
    from hsi.synth.sit import plan_sit, synth_sit_down, synth_stand_up

    keys = ("descent", "settle", "lean_descent", "seated_lean", "rise_flex", "rise_ext",
            "lean_rise")
    base = plan_sit(support, shape, rng)
    params = {k: float(getattr(base, k)) for k in keys}
    fixed = {"posture": base.posture, "arms": base.arms}  # explicit: no draw, same stream

    def synthesize(p: Mapping[str, Any], r: np.random.Generator) -> Motion:
        plan = dataclasses.replace(plan_sit(support, shape, r, **fixed), **dict(p))
        run = synth_stand_up if action == "stand up" else synth_sit_down
        return run(support, shape, r, plan=plan)

    return synthesize, params


def lie_recipe(support: Any, shape: Any, rng: np.random.Generator,
               ) -> tuple[Synthesize, dict[str, Any]]:
    """Lying down on `support` with `hsi.synth.lie`: params are the `LiePlan` timings."""
    from hsi.synth.lie import plan_lie, synth_lie_down

    base = plan_lie(support, shape, rng)
    params = {"swing": float(base.swing), "pause": float(base.pause)}

    def synthesize(p: Mapping[str, Any], r: np.random.Generator) -> Motion:
        plan = dataclasses.replace(plan_lie(support, shape, r), **dict(p))
        return synth_lie_down(support, shape, r, plan=plan)

    return synthesize, params
