"""The pipeline's scene-condition arrow: stage 1's affordance map on the request's crop.

    affordance=none     no scene condition (the `control` generator needs none)
    affordance=model    the stage-1 model (`affordance.predictor.AffordancePredictor`, folder
                        `affordance_checkpoint`) on the crop and the instruction
    affordance=oracle   the ground-truth map of a given motion (`affordance_motion`, any motion
                        file in the scene frame): ablations, and what stage 2 trains on
Models are loaded once per process and folder.
"""

from __future__ import annotations

from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np

from hsi.plugin_types import Grounding, SceneCrop, SceneMap
from msq_hsi.paths import checkpoint_path

if TYPE_CHECKING:
    from affordance.predictor import AffordancePredictor

SOURCES = ("none", "model", "oracle")


class SceneConditionError(ValueError):
    """A scene condition that cannot be made (no model there, no motion for the oracle)."""


@lru_cache(maxsize=2)
def _predictor(folder: str) -> AffordancePredictor:
    from affordance.predictor import AffordancePredictor

    return AffordancePredictor.from_pretrained(folder)


def check_source(source: str, checkpoint: str, motion: str | None,
                 key: str = "affordance_checkpoint") -> None:
    """What a scene condition needs, checked before any work: a stage-1 model folder for
    "model", a motion file for "oracle"; `key` names the checkpoint argument."""
    if source not in SOURCES:
        raise SceneConditionError(f"affordance={source!r}: expected one of {list(SOURCES)}")
    if source == "model":
        folder = checkpoint_path(checkpoint)
        if not (folder / "config.json").is_file():
            raise SceneConditionError(f"{key}={folder}: no stage-1 model there (train one "
                                      "with python -m affordance.train, or pass "
                                      "affordance=none)")
    if source == "oracle" and not motion:
        raise SceneConditionError("affordance=oracle needs affordance_motion=FILE: a motion "
                                  "in the scene frame whose map is the condition")


def load_predictor(path: str, key: str = "affordance_checkpoint") -> AffordancePredictor:
    """The stage-1 model at `path`; `key` is the argument that named it (hsi generate's
    affordance_checkpoint=, hsi affordance's checkpoint=), for the message."""
    check_source("model", path, None, key)
    return _predictor(str(checkpoint_path(path)))


def oracle_map(crop: SceneCrop, motion_path: str | None) -> np.ndarray:
    """The ground-truth map of the motion file `motion_path` (scene frame) on the crop."""
    from affordance.maps import affordance_map
    from msq.io import read_motion
    from scenes.crop import apply_transform

    if not motion_path:
        raise SceneConditionError("affordance=oracle needs affordance_motion=FILE: a motion in "
                                  "the scene frame whose map is the condition")
    joints = read_motion(motion_path).joints
    return affordance_map(crop.points.xyz, apply_transform(crop.matrix, joints))


def scene_condition(crop: SceneCrop, said: Grounding, source: str, checkpoint: str,
                    motion: str | None = None, seed: int = 0) -> Any:
    """The `SceneMap` of the request, or None for source "none" (module docstring)."""
    if source not in SOURCES:
        raise SceneConditionError(f"affordance={source!r}: expected one of {list(SOURCES)}")
    if source == "none":
        return None
    if source == "oracle":
        amap = oracle_map(crop, motion)
    else:
        amap = load_predictor(checkpoint).predict(crop.points, said.text, seed=seed)
    return SceneMap(crop.points, amap, crop.matrix, source)
