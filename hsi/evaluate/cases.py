"""The cases of a batch evaluation: a dataset on disk, recognised by its files, and a seeded
selection of its samples.

The dataset formats (synth, afford_motion, humanise) and how a folder is recognised:
`hsi.synth.humanise.open_dataset`.
A case is one sample: scene, target instance, action, instruction, and the ground-truth motion
(its first pelvis position is where the generated motion starts; scored as the "Real" row).
Selection: the samples of the asked actions, shuffled with `seed` (afford-motion: 2023), the
first `cases`; fewer when the split has fewer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

ACTIONS = ("walk", "sit", "stand up", "lie")


class EvaluationDataError(ValueError):
    """A selection with nothing in it."""


@dataclass(frozen=True)
class Case:
    """One evaluated sample: `index` in the selection, the dataset row `row`, and its fields."""

    index: int
    row: int
    motion_id: str
    scene_id: str
    target_id: int
    action: str
    text: str


def select(dataset: Any, cases: int, actions: list[str], seed: int) -> list[Case]:
    """The seeded selection of the module docstring."""
    unknown = sorted(set(actions) - set(ACTIONS))
    if unknown:
        raise EvaluationDataError(f"actions={actions}: unknown {unknown}; expected a subset of "
                                  f"{list(ACTIONS)}")
    rows = [i for i, a in enumerate(dataset.annotations) if a.action in actions]
    if not rows:
        have = sorted({a.action for a in dataset.annotations})
        raise EvaluationDataError(f"no case of the actions {actions} in split "
                                  f"{dataset.split!r} ({len(dataset.annotations)} samples of "
                                  f"{have or 'no action'})")
    order = np.random.default_rng(seed).permutation(len(rows))[:max(1, int(cases))]
    out = []
    for k, j in enumerate(order):
        ann = dataset.annotations[rows[int(j)]]
        out.append(Case(k, rows[int(j)], ann.motion_id, ann.scene_id, int(ann.object_id),
                        ann.action, ann.text))
    return out
