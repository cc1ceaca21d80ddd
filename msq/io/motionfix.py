"""MotionFix (Athanasiou et al., SIGGRAPH Asia 2024) edit triplets: source motion, target
motion, edit text.

What is public about the release (the authors' loader, athn-nik/motionfix
src/data/motionfix.py): `motionfix.pth.tar` (and `_val` / `_test`) is ONE dictionary
`{sample_id: datum}` written with joblib (a pickle), each datum holding

    "motion_source", "motion_target": {"rots": (T, 3 + 3 * J) SMPL-H axis-angle,
                                       "trans": (T, 3) metres,
                                       "joint_positions": (T, >= 22, 3) metres, z-up (AMASS)}
    "text": the edit instruction (str)

at 30 fps (the loader hard-codes the rate), with the train/val/test split in a `splits.json`
beside it. This reader never unpickles: it opens the file only through
`torch.load(weights_only=True)`, which takes dictionaries of tensors, numbers and strings. The
joblib file as published is not such a file (joblib stores arrays in its own wrapper objects),
so it must first be converted once, where unpickling it is acceptable, to a `torch.save`d dict
of the same keys with tensors. Only "joint_positions" (the first 22 joints, SMPL order, the
same as this project's) is used: a datum without it would need the SMPL-H body model to get
joints, which this project does not ship, and is reported as an error naming the sample.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from msq.motion import Motion, MotionError
from msq.skeleton import NUM_JOINTS

MOTIONFIX_FPS = 30.0
SIDES = ("motion_source", "motion_target")


class MotionFixError(ValueError):
    """A MotionFix file or sample that does not have the expected structure."""


@dataclass
class MotionFixSample:
    id: str
    source: Motion
    target: Motion
    text: str


def _joints(side: Any, where: str) -> np.ndarray:
    if not isinstance(side, dict):
        raise MotionFixError(f"{where}: expected a dict with 'joint_positions', got "
                             f"{type(side).__name__}")
    if "joint_positions" not in side:
        raise MotionFixError(f"{where}: no 'joint_positions' (only {sorted(side)}); joints from "
                             "SMPL-H 'rots'/'trans' need the body model, which msq does not have")
    arr = np.asarray(side["joint_positions"], dtype=np.float32)
    if arr.ndim != 3 or arr.shape[1] < NUM_JOINTS or arr.shape[2] != 3:
        raise MotionFixError(f"{where}: 'joint_positions' of shape {arr.shape}; expected "
                             f"(T, >= {NUM_JOINTS}, 3)")
    return arr[:, :NUM_JOINTS]


def read_motionfix(path: str | os.PathLike, fps: float = MOTIONFIX_FPS
                   ) -> Iterator[MotionFixSample]:
    """Yield the samples of a converted MotionFix dict (see the module doc), in file order."""
    import pickle

    import torch

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"MotionFix file not found: {path}")
    try:
        data = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError) as err:
        raise MotionFixError(
            f"{path}: not loadable with torch.load(weights_only=True) ({str(err)[:200]}); the "
            "published joblib file must be converted to a torch.save'd dict of tensors first "
            "(msq/io/motionfix.py says how)") from None
    if not isinstance(data, dict):
        raise MotionFixError(f"{path}: expected a dict {{sample_id: datum}}, got "
                             f"{type(data).__name__}")
    for key, datum in data.items():
        where = f"{path} sample {key!r}"
        if not isinstance(datum, dict) or set(SIDES) - set(datum) or "text" not in datum:
            raise MotionFixError(f"{where}: expected keys {list(SIDES) + ['text']}")
        text = str(datum["text"])
        try:
            src = Motion(_joints(datum["motion_source"], f"{where} motion_source"), fps,
                         text=text, meta={"source": str(path), "motionfix_id": str(key),
                                          "side": "source"})
            tgt = Motion(_joints(datum["motion_target"], f"{where} motion_target"), fps,
                         text=text, meta={"source": str(path), "motionfix_id": str(key),
                                          "side": "target"})
        except MotionError as err:
            raise MotionFixError(f"{where}: {err}") from None
        yield MotionFixSample(str(key), src, tgt, text)
