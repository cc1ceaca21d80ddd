"""`msq.transformer.COND_TYPES` only grows at the end: row i of a checkpoint's type embedding
(`type_emb.weight`) was trained for entry i, so removing, renaming or reordering an entry would
silently give every shipped bundle's conditions the wrong embedding."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from safetensors import safe_open

from msq.transformer import COND_TYPES, MaskedTransformer, TransformerConfig

REPO = Path(__file__).resolve().parents[2]
# the order the shipped checkpoints were trained with; append new kinds to COND_TYPES (and
# here), never edit these
RELEASED = ("null", "text", "word", "scene", "source")


def test_released_entries_keep_their_rows() -> None:
    assert COND_TYPES[:len(RELEASED)] == RELEASED, (
        f"COND_TYPES {COND_TYPES} no longer starts with the released {RELEASED}: entries may "
        "only be appended (checkpoints index the type embedding by position)")
    assert len(set(COND_TYPES)) == len(COND_TYPES), f"COND_TYPES repeats a name: {COND_TYPES}"


def test_the_embedding_has_one_row_per_entry_in_that_order() -> None:
    model = MaskedTransformer(TransformerConfig(codebook_sizes=[8], width=8, depth=1, heads=1,
                                                text_dim=4))
    weight = model.type_emb.weight
    assert weight.shape[0] == len(COND_TYPES)
    for i, kind in enumerate(COND_TYPES):  # the condition of kind i reads row i
        assert torch.equal(model._type(kind, weight), weight[i])


@pytest.mark.parametrize("bundle", ["msq-t2m", "msq-edit"])
def test_shipped_bundles_were_trained_with_the_released_list(bundle: str) -> None:
    with safe_open(str(REPO / "checkpoints" / bundle / "model.safetensors"), "pt") as fh:
        rows = fh.get_slice("type_emb.weight").get_shape()[0]
    assert rows == len(RELEASED)
