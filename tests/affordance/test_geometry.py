"""affordance.geometry: centres spread over the crop, true nearest neighbours, weights summing
to one, the same geometry for the same crop."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from affordance.geometry import K1, K2, LEVEL1, LEVEL2, Geometry, farthest_points


def _crop(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.random((6000, 3)) * [4, 4, 0.02],             # a floor
                           rng.random((2192, 3)) * [0.5, 0.5, 0.8] + [1, 1, 0]])  # a box


def test_shapes_neighbours_and_weights():
    xyz = _crop()
    g = Geometry.of(xyz)
    assert g.centres1.shape == (LEVEL1,) and g.groups1.shape == (LEVEL1, K1)
    assert g.centres2.shape == (LEVEL2,) and g.groups2.shape == (LEVEL2, K2)
    assert g.up1.shape == (len(xyz), 3) and g.up2.shape == (LEVEL1, 3)
    # the groups hold the true k nearest points of each centre (brute force)
    c = xyz[g.centres1[:20]]
    brute = np.argsort(np.linalg.norm(xyz[None] - c[:, None], axis=-1), axis=1)[:, :K1]
    assert all(set(a) == set(b) for a, b in zip(g.groups1[:20], brute, strict=True))
    np.testing.assert_allclose(g.up1_w.sum(1), 1.0, atol=1e-5)
    np.testing.assert_allclose(g.up2_w.sum(1), 1.0, atol=1e-5)
    again = Geometry.of(xyz)
    assert all(np.array_equal(a, b) for a, b in zip(g.arrays().values(),
                                                   again.arrays().values(), strict=True))


def test_farthest_points_cover_the_crop():
    """FPS leaves no point far from a centre: the covering radius is several times smaller
    than that of as many random points."""
    xyz = _crop(1)
    fps = farthest_points(xyz, LEVEL1)
    rnd = np.random.default_rng(0).choice(len(xyz), LEVEL1, replace=False)
    cover = [cKDTree(xyz[i]).query(xyz)[0].max() for i in (fps, rnd)]
    assert len(set(fps.tolist())) == LEVEL1 and cover[0] < 0.6 * cover[1]


def test_batched_tensors():
    g = Geometry.stack([Geometry.of(_crop(s)) for s in (0, 1)]).tensors()
    assert tuple(g["groups1"].shape) == (2, LEVEL1, K1) and g["up1_w"].dtype.is_floating_point
    one = Geometry.of(_crop()).tensors()
    assert tuple(one["centres1"].shape) == (1, LEVEL1)
