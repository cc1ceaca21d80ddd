"""The point-cloud geometry the stage-1 network needs, computed once per crop on the CPU.

    Geometry.of(xyz)  ->  which points are the level-1 and level-2 centres, their neighbours,
                          and how each point interpolates from the centres

- level 1: `LEVEL1` (512) centres by farthest-point sampling (`fpsample`'s bucket FPS, started at
  point 0 so a crop always gives the same centres), each with its `K1` (16) nearest points;
- level 2: `LEVEL2` (128) centres among the level-1 ones, each with its `K2` (16) nearest
  level-1 centres;
- upsampling: every level-1 centre's 3 nearest level-2 centres and every point's 3 nearest
  level-1 centres, with inverse-distance weights summing to 1 (PointNet++'s feature
  propagation).
Nearest neighbours come from scipy k-d trees (no compiled point ops, no GPU). A crop's geometry
is a handful of small integer arrays, so the training cache stores it beside the points and
inference computes it in about 10 ms per crop.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import torch
from scipy.spatial import cKDTree

LEVEL1, K1 = 512, 16
LEVEL2, K2 = 128, 16
UP_K = 3


def farthest_points(xyz: np.ndarray, n: int) -> np.ndarray:
    """Indices `(n,)` of `n` farthest-point samples of `xyz` `(N, 3)`, deterministic."""
    import fpsample

    pts = np.ascontiguousarray(xyz, dtype=np.float32)
    if n >= len(pts):
        return np.arange(len(pts), dtype=np.int64)
    return np.asarray(fpsample.bucket_fps_kdline_sampling(pts, n, 5, start_idx=0), np.int64)


def _interp(src: np.ndarray, dst: np.ndarray, k: int = UP_K) -> tuple[np.ndarray, np.ndarray]:
    """For each point of `dst` `(M, 3)`: its k nearest points of `src` and inverse-distance
    weights `(M, k)` summing to 1."""
    d, idx = cKDTree(src).query(dst, k=k)
    w = 1.0 / np.maximum(d, 1e-8)
    return idx.astype(np.int64), (w / w.sum(1, keepdims=True)).astype(np.float32)


@dataclass
class Geometry:
    """Index arrays of one crop (or a batch: a leading batch dimension on each).

    centres1 (512,) into the N points; groups1 (512, 16) into the N points; centres2 (128,)
    into the 512 level-1 centres; groups2 (128, 16) into the level-1 centres; up2 / up2_w
    (512, 3): level-2 centres and weights per level-1 centre; up1 / up1_w (N, 3): level-1
    centres and weights per point."""

    centres1: np.ndarray
    groups1: np.ndarray
    centres2: np.ndarray
    groups2: np.ndarray
    up2: np.ndarray
    up2_w: np.ndarray
    up1: np.ndarray
    up1_w: np.ndarray

    @classmethod
    def of(cls, xyz: np.ndarray) -> Geometry:
        """The geometry of one crop's points `(N, 3)` (N >= LEVEL1)."""
        xyz = np.asarray(xyz, np.float64)
        if len(xyz) < LEVEL1:
            raise ValueError(f"a crop needs at least {LEVEL1} points, got {len(xyz)}")
        c1 = farthest_points(xyz, LEVEL1)
        p1 = xyz[c1]
        g1 = cKDTree(xyz).query(p1, k=K1)[1]
        c2 = farthest_points(p1, LEVEL2)
        p2 = p1[c2]
        g2 = cKDTree(p1).query(p2, k=K2)[1]
        up2, up2_w = _interp(p2, p1)
        up1, up1_w = _interp(p1, xyz)
        return cls(c1, g1.astype(np.int64), c2, g2.astype(np.int64), up2, up2_w, up1, up1_w)

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def stack(cls, items: list[Geometry]) -> Geometry:
        return cls(**{f.name: np.stack([getattr(g, f.name) for g in items])
                      for f in fields(cls)})

    def tensors(self, device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
        """Torch tensors with a batch dimension (added for a single crop): int64 indices,
        float32 weights."""
        batched = np.ndim(self.centres1) == 2
        return {f.name: torch.as_tensor(
            getattr(self, f.name) if batched else np.asarray(getattr(self, f.name))[None],
            dtype=torch.float32 if f.name.endswith("_w") else torch.int64, device=device)
            for f in fields(self)}


def gather(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Rows of `x` `(B, N, C)` at `idx` `(B, ...)` -> `(B, ..., C)`."""
    b = x.shape[0]
    flat = idx.reshape(b, -1)
    out = torch.gather(x, 1, flat[..., None].expand(-1, -1, x.shape[-1]))
    return out.reshape(*idx.shape, x.shape[-1])
