"""`hsi score`: the HUMANISE figures of a motion file in a scene (configs/score.yaml).

    hsi score motion=M.npz scene=SCENE [target=LABEL_OR_ID] [action=...] [scorer=proxy]
              [loader=auto] [json=OUT.json] [option=value ...]
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, fields
from typing import Any

from hsi.scoring.scorer import UNITS, ScoreConfig, anchor_frame
from scenes.scene import Scene


@dataclass
class ScoreCommandConfig(ScoreConfig):
    """configs/score.yaml: `hsi score motion=M.npz scene=SCENE target=LABEL_OR_ID action=...`."""

    _none_allowed = True
    contact_threshold: float | None = None  # null: the scorer's own default
    motion: str | None = None       # required
    scene: str | None = None        # required
    target: str | None = None       # instance id or label (one instance); null: no goal distance
    action: str | None = None       # null: the motion's text decides the anchor frame
    scorer: str = "proxy"
    loader: str = "auto"            # scene_loader plugin (auto: by the scene's form)
    num_points: int = 8192
    seed: int = 0
    json: str | None = None         # also write the figures to this JSON file


def resolve_target(scene: Scene, target: str) -> int:
    """The instance id that `target` names: an integer id, or a label with exactly one
    instance."""
    text = str(target).strip()
    if re.fullmatch(r"-?\d+", text):
        ids = [i.id for i in scene.instances]
        if int(text) not in ids:
            raise ValueError(f"target={text}: scene {scene.name!r} has no instance {text}; "
                             f"ids: {ids}")
        return int(text)
    found = scene.instances_by_label(text)
    if not found:
        raise ValueError(f"target={text!r}: no instance with that label in scene "
                         f"{scene.name!r}; labels: {', '.join(scene.labels)}")
    if len(found) > 1:
        listed = ", ".join(f"{i.id} ({i.label})" for i in found)
        raise ValueError(f"target={text!r} is ambiguous ({len(found)} instances): pass "
                         f"target=ID, one of {listed}")
    return found[0].id


def run_score(cfg: ScoreCommandConfig) -> dict[str, Any]:
    from hsi.plugins import PluginError, get, load_scene
    from msq.io import read_motion
    from msq_hsi.atomic import write_atomic

    try:
        scorer = get("scorer", cfg.scorer)
    except PluginError as err:  # a bad scorer= is a config error, reported in one line
        raise ValueError(str(err)) from None
    # options left null take the scorer's own default (humanise: contact_threshold 0)
    options = {f.name: getattr(cfg, f.name) for f in fields(ScoreConfig)
               if getattr(cfg, f.name) is not None}
    ScoreConfig(**options)  # reject bad values before loading anything
    motion = read_motion(cfg.motion)
    scene = load_scene(cfg.scene, cfg.loader)
    points = scene.points(cfg.num_points, seed=cfg.seed)
    mask = None
    if cfg.target is not None:
        target_id = resolve_target(scene, cfg.target)
        mask = points.instance == target_id
        if not mask.any():
            raise ValueError(f"target {target_id} got no points among {cfg.num_points}; "
                             "raise num_points=")
    action = cfg.action if cfg.action is not None else motion.text
    figures = scorer(motion, points, mask, action, scene=scene, **options)
    print(f"motion {cfg.motion} ({motion.num_frames} frames @ {motion.fps:g} fps), "
          f"scene {scene.name or cfg.scene}, target {cfg.target}, anchor frame "
          f"{anchor_frame(action, motion.num_frames)} (action {action!r}), scorer {cfg.scorer}")
    for name, value in figures.items():
        print(f"  {name:<24} {value:10.4f} {UNITS.get(name, '')}")
    result = {"figures": figures, "config": asdict(cfg)}
    if cfg.json:
        write_atomic(cfg.json, json.dumps(result, indent=2) + "\n")
    return result


def main(overrides: list[str]) -> dict[str, Any]:
    """`hsi score motion=M.npz scene=SCENE [target=..] [action=..] [json=..] [option=value]`;
    the str keys (motion, scene, target, action, json, loader) are taken verbatim."""
    from msq.config import ConfigError, compose
    from msq_hsi.atomic import check_output

    cfg = compose("score", overrides, ScoreCommandConfig)
    missing = [k for k in ("motion", "scene") if not getattr(cfg, k)]
    if missing:
        raise ConfigError(f"hsi score needs {' and '.join(f'{k}=...' for k in missing)}")
    if cfg.json:
        check_output(cfg.json, "json", (".json",))
    if cfg.num_points < 1:
        raise ConfigError(f"num_points={cfg.num_points}: expected at least 1 scene point")
    return run_score(cfg)
