"""affordance.tokens: 128 condition tokens per crop, carried by a generator bundle as an extra
module and rebuilt from its registered kind."""

from __future__ import annotations

import numpy as np
import torch

from affordance.geometry import Geometry
from affordance.tokens import KIND, AffordanceTokens, TokensConfig
from msq.checkpoint import module_kinds


def test_tokens_shape_and_the_map_matters():
    torch.manual_seed(0)
    enc = AffordanceTokens(TokensConfig(dim=96)).eval()
    xyz = (np.random.default_rng(0).random((2, 4096, 3)) * 4).astype(np.float32)
    geo = Geometry.stack([Geometry.of(x) for x in xyz]).tensors()
    amap = torch.rand(2, 4096, 6)
    out = enc(torch.from_numpy(xyz), torch.rand(2, 4096, 3), amap, geo)
    assert out.shape == (2, 128, 96) and torch.isfinite(out).all()
    other = enc(torch.from_numpy(xyz), torch.rand(2, 4096, 3), 1 - amap, geo)
    assert (out - other).abs().mean() > 1e-3


def test_a_generator_bundle_carries_the_encoder(tmp_path):
    from msq.transformer_io import load_generator, save_generator
    from tests.msq.tasks_helpers import tiny_generator

    assert KIND in module_kinds()
    gen = tiny_generator()
    torch.manual_seed(1)
    gen.extras = {"scene_encoder": AffordanceTokens(TokensConfig(dim=32))}
    save_generator(tmp_path / "b", gen)
    back = load_generator(tmp_path / "b")
    enc = back.extras["scene_encoder"]
    assert isinstance(enc, AffordanceTokens) and enc.cfg.dim == 32
    for a, b in zip(gen.extras["scene_encoder"].state_dict().values(),
                    enc.state_dict().values(), strict=True):
        assert torch.equal(a, b)


def test_a_map_of_the_wrong_shape_is_refused():
    import pytest

    from affordance.tokens import MapShapeError

    enc = AffordanceTokens()
    xyz = torch.rand(1, 1024, 3)
    geo = Geometry.of(xyz[0].numpy()).tensors()
    with pytest.raises(MapShapeError, match=r"expected \(1, 1024, 6\).*got \(1, 1024, 5\)"):
        enc(xyz, torch.rand(1, 1024, 3), torch.rand(1, 1024, 5), geo)
    with pytest.raises(MapShapeError, match="not its normalised form"):
        enc(xyz, torch.rand(1, 1024, 3), torch.rand(1, 1024, 6) * 3, geo)
