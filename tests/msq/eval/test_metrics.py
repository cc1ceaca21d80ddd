"""Evaluation metrics (msq.eval.metrics) on inputs whose answers are known in closed form (MPJPE
and foot skating: tests/msq/test_metrics.py)."""

from __future__ import annotations

import numpy as np
import pytest

from msq.eval import metrics as M


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def test_r_precision_identical_embeddings_is_perfect() -> None:
    emb = _unit(np.random.default_rng(0).normal(size=(96, 16)))
    out = M.r_precision(emb, emb, rng=np.random.default_rng(1))
    assert out == {"top1": 1.0, "top2": 1.0, "top3": 1.0, "mm_dist": 0.0}


def test_r_precision_unrelated_pairs_sit_at_chance() -> None:
    rng = np.random.default_rng(0)
    m, t = _unit(rng.normal(size=(2, 32 * 400, 8)))
    out = M.r_precision(m, t, rng=rng)
    # each of the 32 texts is equally likely to be nearest: top-k = k / 32
    for k in (1, 2, 3):
        assert abs(out[f"top{k}"] - k / 32) < 0.01
    # two independent unit vectors in 8-D: E|a - b| = E sqrt(2 - 2 cos) is about 1.38
    assert 1.3 < out["mm_dist"] < 1.45


def test_r_precision_ranks_and_drops_incomplete_batch() -> None:
    m, t = np.eye(4), np.eye(4)
    t[0] = [0.8, 0.0, 0.6, 0.0]    # motion 0's own text at 0.632 ...
    t[1] = [0.9, 0.436, 0.0, 0.0]  # ... and text 1 nearer (0.447): motion 0 ranks it 2nd
    out = M.r_precision(m, t, batch_size=4)
    assert (out["top1"], out["top2"]) == (0.75, 1.0)
    # a tie ranks against the motion: texts 0 and 1 identical
    t = np.eye(4)
    t[1] = t[0]
    out = M.r_precision(m, t, batch_size=4)
    # motion 0 ties with text 1 (rank 2); motion 1 is sqrt 2 from all four texts (rank 4)
    assert (out["top1"], out["top2"], out["top3"]) == (0.5, 0.75, 0.75)
    # the same caption written for motions 0 and 1: the twin is not a competitor, so motion 0
    # ranks 1st; motion 1 still ties with texts 2 and 3 (rank 3)
    out = M.r_precision(m, t, batch_size=4, text_ids=[0, 0, 1, 2])
    assert (out["top1"], out["top2"], out["top3"]) == (0.75, 0.75, 1.0)
    with pytest.raises(ValueError, match="text_ids has 3 entries for 4 pairs"):
        M.r_precision(m, t, batch_size=4, text_ids=[0, 0, 1])
    # 5 pairs in batches of 4: the fifth is dropped, so its bad pairing does not count
    m5, t5 = np.eye(5), np.eye(5)
    t5[4] = -1.0
    assert M.r_precision(m5, t5, batch_size=4)["top1"] == 1.0


def test_fid_of_itself_and_of_a_shifted_set() -> None:
    a = np.random.default_rng(0).normal(size=(500, 6)) @ np.diag([1, 2, 3, 1, 0.5, 1])
    shift = np.array([1.0, -2.0, 0.5, 0.0, 0.0, 3.0])
    assert M.frechet_distance(a, a) == pytest.approx(0.0, abs=1e-6)
    # equal covariances: the trace term vanishes and FID = |shift|^2
    assert M.frechet_distance(a, a + shift) == pytest.approx(shift @ shift, rel=1e-6)
    # two Gaussians with diagonal covariances: FID = |dmu|^2 + sum (sqrt(s1) - sqrt(s2))^2
    b = a * 2.0 + shift
    s = np.var(a, axis=0, ddof=1)
    closed = shift @ shift + np.sum((np.sqrt(s) - np.sqrt(4 * s)) ** 2)
    assert M.frechet_distance(a, b) == pytest.approx(closed, rel=0.05)


def test_diversity_and_multimodality_of_known_points() -> None:
    rng = np.random.default_rng(0)
    simplex = 3.0 * np.eye(10)  # every pair of distinct points is 3 sqrt(2) apart
    assert M.diversity(simplex, rng) == pytest.approx(3.0 * np.sqrt(2))
    assert M.diversity(simplex, rng, times=4) == pytest.approx(3.0 * np.sqrt(2))
    groups = np.stack([simplex, 0.5 * simplex])  # per text 3 sqrt2 and 1.5 sqrt2
    assert M.multimodality(groups, rng) == pytest.approx(2.25 * np.sqrt(2))
    with pytest.raises(ValueError, match="G >= 2"):
        M.multimodality(simplex[:, None, :], rng)


def test_motionfix_retrieval() -> None:
    rng = np.random.default_rng(0)
    target = _unit(rng.normal(size=(64, 12)))
    source = _unit(rng.normal(size=(64, 12)))
    out = M.motionfix_retrieval(target, target, source, rng=rng)
    assert out["g2t_R@1"] == 1.0 and out["g2t_AvgR"] == 1.0
    # unrelated gallery: own item's rank is uniform on 1..32, mean 16.5
    assert 8 < out["g2s_AvgR"] < 25 and out["g2s_R@3"] < 0.3
    # query 1's cosines to the gallery: 0.6, 0.48 (own), 0.8 -> rank 3
    query = np.array([[1, 0, 0], [0.6, 0, 0.8], [0, 0, 1.0]])
    gallery = np.array([[1, 0, 0], [0.8, 0.6, 0], [0, 0, 1.0]])
    assert M.retrieval_ranks(query, gallery, batch_size=3).tolist() == [1, 3, 1]


def test_confidence_interval_formula() -> None:
    values = [1.0, 2.0, 3.0, 4.0]
    mean, half = M.confidence_interval(values)
    assert mean == 2.5
    assert half == pytest.approx(1.96 * np.sqrt(1.25) / 2.0)  # population std of 1..4
    assert M.confidence_interval([7.0]) == (7.0, 0.0)
    with pytest.raises(ValueError):
        M.confidence_interval([])


def test_bad_shapes_are_named() -> None:
    with pytest.raises(ValueError, match="paired row by row"):
        M.r_precision(np.zeros((32, 4)), np.zeros((31, 4)))
    with pytest.raises(ValueError, match="no batch of 32"):
        M.r_precision(np.zeros((10, 4)), np.zeros((10, 4)))
    with pytest.raises(ValueError, match="same width"):
        M.frechet_distance(np.zeros((5, 3)), np.zeros((5, 4)))
