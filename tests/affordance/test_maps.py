"""affordance.maps: the ground-truth map by its definition, on a real CMU walk when present."""

from __future__ import annotations

import numpy as np
import pytest

from affordance.maps import JOINTS, SIGMA, MapError, MapStats, affordance_map, joint_distances


def _walk() -> np.ndarray:
    t = np.linspace(0.0, 2.0, 60)
    j = np.zeros((60, 22, 3))
    j[:, :, 0] = t[:, None]                 # every joint walks along +x ...
    j[:, :, 2] = np.linspace(0.0, 1.6, 22)  # ... at its own height
    return j


def test_values_follow_the_definition():
    j = _walk()
    pts = np.array([j[30, 0], [1.0, 0.5, 0.0], [-1.0, 0.0, 0.0], [5.0, 5.0, 5.0]])
    d = joint_distances(pts, j)
    # brute force: min over frames of the distance to each selected joint
    want = np.linalg.norm(pts[:, None, None] - j[None][:, :, list(JOINTS)], axis=-1).min(1)
    np.testing.assert_allclose(d, want, atol=1e-5)
    m = affordance_map(pts, j)
    np.testing.assert_allclose(m, np.exp(-want ** 2 / (2 * SIGMA ** 2)), rtol=1e-5)
    assert m[0, 0] == pytest.approx(1.0, abs=1e-6)              # a pelvis position
    assert m[2, 0] == pytest.approx(np.exp(-1 / (2 * 0.64)), rel=1e-5)  # 1 m behind its start
    assert m[3].max() < 1e-6 and m.dtype == np.float32


def test_real_take_map_is_highest_under_the_path(cmu_dir):
    from msq.io import load_bvh

    j = load_bvh(cmu_dir / "131_01.bvh").joints
    path = j[::10, 0]
    grid = np.stack(np.meshgrid(np.linspace(path[:, 0].min() - 2, path[:, 0].max() + 2, 40),
                                np.linspace(path[:, 1].min() - 2, path[:, 1].max() + 2, 40),
                                [0.9]), -1).reshape(-1, 3)
    m = affordance_map(grid, j)
    near = np.linalg.norm(grid[:, None, :2] - path[None, :, :2], axis=-1).min(1) < 0.1
    assert m[near, 0].mean() > 0.95 and m[~near, 0].mean() < m[near, 0].mean()


def test_stats_and_errors():
    maps = np.random.default_rng(0).random((4, 100, 6)).astype(np.float32)
    stats = MapStats.of(maps)
    np.testing.assert_allclose(stats.denormalise(stats.normalise(maps)), maps, atol=1e-5)
    assert abs(stats.normalise(maps).reshape(-1, 6).mean(0)).max() < 1e-4
    assert MapStats.from_dict(stats.to_dict()).mean.tolist() == stats.mean.tolist()
    with pytest.raises(MapError, match=r"\(T, 22, 3\)"):
        affordance_map(np.zeros((3, 3)), np.zeros((5, 21, 3)))
    with pytest.raises(MapError, match="NaN"):
        affordance_map(np.full((3, 3), np.nan), _walk())
    with pytest.raises(MapError, match="6 means"):
        MapStats.from_dict({"mean": [0.0], "std": [1.0]})
