"""Generation metrics in the evaluator's embedding space; the ones on joints (MPJPE, foot
skating) are msq.metrics.

All functions are pure: numpy arrays in, floats (or dicts of floats) out; randomness only through
an explicit `rng` (`np.random.Generator`) so a number can be reproduced from its seed.

Protocols (HumanML3D, Guo et al. 2022, and its evaluation script, unless said otherwise):
- R-precision and MM-Dist: the pairs are shuffled and cut into batches of 32 (the last,
  incomplete batch is dropped); each motion is ranked against the 32 texts of its batch (its own
  and 31 others) by Euclidean distance. Our embeddings are L2-normalised, so distances lie in
  [0, 2] and are not comparable with the published HumanML3D numbers, only with each other.
- Diversity: mean distance over `min(300, N)` random pairs of *distinct* items (HumanML3D draws
  300 pairs and needs N >= 300; for smaller sets we draw fewer; distinct pairs keep a point from
  being paired with itself, so the figure does not depend on N through zero-distance pairs).
- MultiModality: per text, mean distance over `min(10, G)` random distinct pairs of its `G`
  generations (HumanML3D: 10 pairs of 20), averaged over texts.
- MotionFix retrieval (Athanasiou et al. 2024): generated-to-target and generated-to-source
  R@1/2/3 and the average rank AvgR (1 = best) in batches of 32, by cosine similarity.
- 95% confidence interval over repeated runs: mean +- 1.96 std / sqrt(n), with the population std
  (ddof=0) as HumanML3D's script computes it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import linalg


def _check_pairs(a: np.ndarray, b: np.ndarray, names: tuple[str, str]) -> tuple[np.ndarray,
                                                                                 np.ndarray]:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.ndim != 2 or b.ndim != 2:
        raise ValueError(f"{names[0]} and {names[1]} must be (N, D) arrays, got shapes "
                         f"{a.shape} and {b.shape}")
    if a.shape != b.shape:
        raise ValueError(f"{names[0]} {a.shape} and {names[1]} {b.shape} must be paired row by "
                         "row: same number of items and the same width")
    return a, b


def _batches(n: int, batch_size: int, rng: np.random.Generator | None) -> list[np.ndarray]:
    if n < batch_size:
        raise ValueError(f"{n} pairs give no batch of {batch_size}; pass batch_size <= {n}")
    order = rng.permutation(n) if rng is not None else np.arange(n)
    return [order[a:a + batch_size] for a in range(0, n - batch_size + 1, batch_size)]


def r_precision(motion_emb: np.ndarray, text_emb: np.ndarray, batch_size: int = 32,
                top_k: Sequence[int] = (1, 2, 3), rng: np.random.Generator | None = None,
                text_ids: Sequence[int] | np.ndarray | None = None) -> dict[str, float]:
    """R-precision (HumanML3D protocol) and MM-Dist.

    `motion_emb (N, D)`, `text_emb (N, D)`: row i of each is one pair. `rng` shuffles the pairs
    before cutting batches of `batch_size` (None = in order). Returns `{"top1": ..., "top2": ...,
    "top3": ..., "mm_dist": ...}`: top-k the fraction of motions whose own text is among the k
    nearest texts of their batch, mm_dist the mean distance motion <-> own text over the same
    pairs. Ties count against the motion (a text at the same distance ranks first).

    `text_ids (N,)`: caption identity; a text of the batch with the same id as the motion's own
    (the very same caption, written for another motion) is not a competitor, since retrieving
    it is not an error. None = every other text competes (right when captions are unique).
    """
    m, t = _check_pairs(motion_emb, text_emb, ("motion_emb", "text_emb"))
    ids = np.arange(len(m)) if text_ids is None else np.asarray(text_ids).reshape(-1)
    if len(ids) != len(m):
        raise ValueError(f"text_ids has {len(ids)} entries for {len(m)} pairs")
    hits = np.zeros(len(top_k))
    dists, count = [], 0
    for idx in _batches(len(m), batch_size, rng):
        d = np.linalg.norm(m[idx, None, :] - t[None, idx, :], axis=-1)  # (B, B)
        own = np.diag(d)
        same = ids[idx][:, None] == ids[idx][None, :]  # includes the own text
        rank = 1 + ((d <= own[:, None]) & ~same).sum(1)  # 1 = own nearest; ties pessimistic
        hits += [(rank <= k).sum() for k in top_k]
        dists.append(own)
        count += len(idx)
    out = {f"top{k}": float(h / count) for k, h in zip(top_k, hits, strict=True)}
    out["mm_dist"] = float(np.concatenate(dists).mean())
    return out


def frechet_distance(a: np.ndarray, b: np.ndarray) -> float:
    """FID between two embedding sets `a (N, D)`, `b (M, D)`: the Frechet distance between the
    Gaussians of their means and covariances, |mu_a - mu_b|^2 + Tr(S_a + S_b - 2 (S_a S_b)^1/2).
    Covariances use ddof=1 (numpy's `np.cov`), as the HumanML3D script does."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    if a.ndim != 2 or b.ndim != 2 or a.shape[1] != b.shape[1]:
        raise ValueError(f"FID needs two (N, D) sets of the same width, got {a.shape} and "
                         f"{b.shape}")
    if len(a) < 2 or len(b) < 2:
        raise ValueError(f"FID needs at least 2 items per set, got {len(a)} and {len(b)}")
    mu_a, mu_b = a.mean(0), b.mean(0)
    s_a, s_b = np.cov(a, rowvar=False), np.cov(b, rowvar=False)
    covmean = linalg.sqrtm(s_a @ s_b)
    if not np.isfinite(covmean).all():  # singular product: regularise as the reference does
        eps = np.eye(len(s_a)) * 1e-6
        covmean = linalg.sqrtm((s_a + eps) @ (s_b + eps))
    covmean = np.real(covmean)
    diff = mu_a - mu_b
    return float(max(diff @ diff + np.trace(s_a) + np.trace(s_b) - 2.0 * np.trace(covmean),
                     0.0))


def _distinct_pairs(n: int, times: int, rng: np.random.Generator) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """`times` pairs (i, j), i != j, i without repetition."""
    first = rng.choice(n, size=times, replace=False)
    second = (first + rng.integers(1, n, size=times)) % n
    return first, second


def diversity(emb: np.ndarray, rng: np.random.Generator, times: int = 300) -> float:
    """Mean distance between `min(times, N)` random pairs of distinct rows of `emb (N, D)`."""
    emb = np.asarray(emb, np.float64)
    if emb.ndim != 2 or len(emb) < 2:
        raise ValueError(f"diversity needs an (N >= 2, D) array, got shape {emb.shape}")
    i, j = _distinct_pairs(len(emb), min(times, len(emb)), rng)
    return float(np.linalg.norm(emb[i] - emb[j], axis=-1).mean())


def multimodality(emb: np.ndarray, rng: np.random.Generator, times: int = 10) -> float:
    """MultiModality of `emb (K, G, D)`: K texts, G generations each. Per text the mean
    distance of `min(times, G)` random distinct pairs of its generations; mean over texts."""
    emb = np.asarray(emb, np.float64)
    if emb.ndim != 3 or emb.shape[1] < 2:
        raise ValueError(f"multimodality needs (K texts, G >= 2 generations, D), got shape "
                         f"{emb.shape}")
    per_text = []
    for group in emb:
        i, j = _distinct_pairs(len(group), min(times, len(group)), rng)
        per_text.append(np.linalg.norm(group[i] - group[j], axis=-1).mean())
    return float(np.mean(per_text))


def retrieval_ranks(query: np.ndarray, gallery: np.ndarray, batch_size: int = 32,
                    rng: np.random.Generator | None = None) -> np.ndarray:
    """Rank (1 = best) of each query's own gallery item among the `batch_size` items of its
    batch, by cosine similarity. `query (N, D)`, `gallery (N, D)` paired by row; returns the
    ranks `(N',)` of the queries in full batches (N' = N rounded down to the batch size)."""
    q, g = _check_pairs(query, gallery, ("query", "gallery"))
    q = q / np.maximum(np.linalg.norm(q, axis=1, keepdims=True), 1e-12)
    g = g / np.maximum(np.linalg.norm(g, axis=1, keepdims=True), 1e-12)
    ranks = []
    for idx in _batches(len(q), batch_size, rng):
        sim = q[idx] @ g[idx].T  # (B, B)
        ranks.append((sim >= np.diag(sim)[:, None]).sum(1))
    return np.concatenate(ranks)


def motionfix_retrieval(generated: np.ndarray, target: np.ndarray, source: np.ndarray,
                        batch_size: int = 32, ks: Sequence[int] = (1, 2, 3),
                        rng: np.random.Generator | None = None) -> dict[str, float]:
    """MotionFix metrics: `generated`, `target`, `source` all `(N, D)` paired by row. Returns
    `{"g2t_R@1", ..., "g2t_AvgR", "g2s_R@1", ..., "g2s_AvgR"}` (R@k in [0, 1])."""
    order = rng.permutation(len(generated)) if rng is not None else None
    out: dict[str, float] = {}
    for name, gallery in (("g2t", target), ("g2s", source)):
        q, g = np.asarray(generated), np.asarray(gallery)
        if order is not None and len(q) == len(g):  # the same batches for both galleries
            q, g = q[order], g[order]
        ranks = retrieval_ranks(q, g, batch_size)
        out.update({f"{name}_R@{k}": float((ranks <= k).mean()) for k in ks})
        out[f"{name}_AvgR"] = float(ranks.mean())
    return out


def confidence_interval(values: Sequence[float]) -> tuple[float, float]:
    """`(mean, half_width)` of the 95% interval over repeated runs: 1.96 std / sqrt(n), the
    population std (ddof=0) as in HumanML3D's evaluation script."""
    v = np.asarray(values, np.float64).reshape(-1)
    if v.size == 0:
        raise ValueError("confidence_interval needs at least one value")
    return float(v.mean()), float(1.96 * v.std() / np.sqrt(v.size))
