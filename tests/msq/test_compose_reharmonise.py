"""Re-harmonisation of composed ids (msq.compose seam/boundary masks + msq.tasks.reharmonise):
only the re-masked tokens change."""

from __future__ import annotations

import pytest
import torch

from msq.compose import boundary_mask, compose_ids, seam_mask
from msq.tasks import TaskError, reharmonise
from msq.tasks.common import encode_ids, motion_features
from tests.msq.tasks_helpers import tiny_generator, walk_motion


def test_seam_mask_covers_the_cut_on_every_scale():
    masks = seam_mask([4, 10, 20], at=0.5, window=0.2)
    assert masks[0].tolist() == [False, True, True, False]      # A's last and B's first
    assert masks[1].nonzero()[:, 0].tolist() == [4, 5]          # centres 0.45, 0.55
    assert masks[2].nonzero()[:, 0].tolist() == [8, 9, 10, 11]  # centres 0.425 .. 0.575
    assert seam_mask([6], at=0.0, window=0.1)[0].tolist() == [True] + [False] * 5
    with pytest.raises(ValueError, match="window in"):
        seam_mask([4], 0.5, 0.0)


def test_boundary_mask_takes_bs_coarsest_scales():
    masks = boundary_mask([2, 3, 4], scale=1, width=2)
    assert [m.all().item() for m in masks] == [False, True, True]
    assert not masks[0].any()
    with pytest.raises(ValueError, match="B must contribute a scale"):
        boundary_mask([2, 3], scale=2)


def test_reharmonise_changes_only_the_masked_tokens():
    torch.set_num_threads(1)
    gen = tiny_generator()
    a = walk_motion(61)
    b = walk_motion(61)
    b.joints[..., 0] *= -1.0
    ids_a = [i[0] for i in encode_ids(gen, motion_features(gen, a))]
    ids_b = [i[0] for i in encode_ids(gen, motion_features(gen, b))]
    ids = compose_ids(ids_a, ids_b, "temporal", at=0.5)
    regen = seam_mask([len(i) for i in ids], 0.5, 0.2)
    out = reharmonise(gen, ids, regen, steps=2, seed=0)
    changed = 0
    for o, i, r in zip(out, ids, regen, strict=True):
        assert torch.equal(o[0][~r], i[~r])                      # everything else is fixed
        changed += int((o[0][r] != i[r]).sum())
    assert changed > 0
    with pytest.raises(TaskError, match="keeps no token"):
        reharmonise(gen, ids, [torch.ones_like(i, dtype=torch.bool) for i in ids])
