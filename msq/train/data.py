"""Motion windows for tokenizer training: features of one representation at its frame rate.

Sources (any subset, chosen by config):
- a folder of Motion NPZ files (`tools/make_motion_corpus.py` writes one per seed; any Motion NPZ
  folder works), or one NPZ holding `features (N, T, D)` and `lengths (N,)` already encoded;
- the real CMU BVH takes (`../shared/data/cmu`), by take name; takes whose header rate is wrong
  get their true rate from `CMU_TRUE_FPS`;
- a HumanML3D folder (`msq.io.HumanML3D`, one split).

Every motion is resampled to the representation's rate (`Motion.resample`, explicit), encoded
whole (h3d263's velocities need the neighbouring frames) and then cut into fixed windows of
`window` frames with `stride`; a motion shorter than a window gives one shorter, padded window.
The window list is fixed at build time, so "data position" is just (epoch, batch index): the
sampler's permutation depends only on (seed, epoch).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from msq.motion import Motion
from msq.representation import get_representation
from msq_hsi.npz import open_npz

# takes whose BVH header says 120 fps but that were captured at 60 (../shared/data/cmu/SOURCES.md)
CMU_TRUE_FPS = {"74_12": 60.0, "19_14": 60.0}


@dataclass
class MotionClip:
    """Encoded features of one motion: `features (T, D)` float32; `name` says where it came
    from (file stem or take), `source` which kind of source ("synthetic", "cmu", ...)."""

    name: str
    features: np.ndarray
    source: str


def load_cmu(root: str | Path, takes: Sequence[str]) -> list[Motion]:
    """CMU takes by name (`"131_01"`), loaded with their true frame rate."""
    from msq.io import load_bvh

    root = Path(root)
    out = []
    for take in takes:
        path = root / f"{take}.bvh"
        if not path.is_file():
            raise FileNotFoundError(f"CMU take {take!r} not found: {path}")
        m = load_bvh(path, fps=CMU_TRUE_FPS.get(take))
        out.append(m.copy(meta=dict(m.meta, name=take)))
    return out


def load_motion_folder(folder: str | Path, limit: int | None = None,
                       tool: str = "tools/make_motion_corpus.py") -> list[Motion]:
    """All `*.npz` Motion files of `folder`, sorted by name (so the order is reproducible);
    `tool`: the script that makes such a folder, named when it is missing."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"motion folder not found: {folder} (make one with "
                                f"{tool} --out FOLDER)")
    paths = sorted(folder.glob("*.npz"))[:limit]
    if not paths:
        raise FileNotFoundError(f"{folder}: no .npz motion files")
    return [Motion.load(p).copy(meta={"name": p.stem}) for p in paths]


def encode_motions(motions: Sequence[Motion], representation: str, fps: float,
                   source: str) -> list[MotionClip]:
    """Resample each motion to `fps` and encode it with `representation`."""
    rep = get_representation(representation, **({"fps": fps} if representation == "h3d263"
                                                 else {}))
    clips = []
    for m in motions:
        m = m.resample(fps)
        if m.num_frames < 8:  # below two latent steps there is nothing to learn from
            continue
        clips.append(MotionClip(str(m.meta.get("name", "")), rep.encode(m.joints), source))
    return clips


def load_feature_npz(path: str | Path, dim: int) -> list[MotionClip]:
    """One NPZ with `features (N, T, D)` and `lengths (N,)` (no pickle)."""
    with open_npz(path, "a folder of Motion NPZ, or one NPZ of features (N, T, D) and lengths "
                  "(N,)") as data:
        missing = {"features", "lengths"} - set(data.files)
        if missing:
            raise ValueError(f"{path}: missing key(s) {sorted(missing)}; a features NPZ holds "
                             "features (N, T, D) and lengths (N,)")
        feats, lengths = data["features"], data["lengths"]
    if feats.ndim != 3 or feats.shape[-1] != dim:
        raise ValueError(f"{path}: features of shape {feats.shape}; expected (N, T, {dim})")
    return [MotionClip(f"{Path(path).stem}[{i}]", feats[i, : int(n)].astype(np.float32), "npz")
            for i, n in enumerate(lengths)]


def load_humanml3d(root: str | Path, split: str, representation: str,
                   fps: float) -> list[MotionClip]:
    """HumanML3D samples: the released features for h3d263 at 20 fps, else the joints
    re-encoded (resampled to `fps`)."""
    from msq.io import HumanML3D

    ds = HumanML3D(root, split=split)
    if representation == "h3d263" and abs(fps - ds.fps) < 1e-6:
        return [MotionClip(s.key, s.features.astype(np.float32), "humanml3d") for s in ds]
    motions = [Motion(s.joints, ds.fps, meta={"name": s.key}) for s in ds]
    return encode_motions(motions, representation, fps, "humanml3d")


def load_clips(path: str | None, representation: str, fps: float, dim: int,
               limit: int | None = None) -> list[MotionClip]:
    """A synthetic/Motion NPZ folder or a single features NPZ; [] for None."""
    if not path:
        return []
    p = Path(path)
    if p.is_file():
        return load_feature_npz(p, dim)
    return encode_motions(load_motion_folder(p, limit), representation, fps, "synthetic")


def feature_stats(clips: Sequence[MotionClip], transform: Callable[[np.ndarray], np.ndarray]
                  | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per-channel mean and std `(D,)` over every frame of `clips` (float64 accumulation), of
    `transform(features)` when given (a tokenizer's `model_space`)."""
    allf = np.concatenate([c.features for c in clips]).astype(np.float64)
    if transform is not None:
        allf = transform(allf)
    return allf.mean(0).astype(np.float32), allf.std(0).astype(np.float32)


class MotionWindows(torch.utils.data.Dataset):
    """Fixed windows over clips: item i -> `(features (window, D) float32 zero-padded, length)`."""

    def __init__(self, clips: Sequence[MotionClip], window: int, stride: int | None = None):
        if not clips:
            raise ValueError("no motions to cut windows from (check the data config)")
        self.clips, self.window = list(clips), int(window)
        stride = int(stride or window)
        self.index: list[tuple[int, int, int]] = []  # (clip, start, length)
        for c, clip in enumerate(self.clips):
            n = len(clip.features)
            if n <= window:
                self.index.append((c, 0, n))
                continue
            starts = list(range(0, n - window + 1, stride))
            if starts[-1] != n - window:  # cover the tail too
                starts.append(n - window)
            self.index += [(c, s, window) for s in starts]
        self.dim = int(self.clips[0].features.shape[1])

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, i: int) -> tuple[torch.Tensor, int]:
        c, s, n = self.index[i]
        x = np.zeros((self.window, self.dim), np.float32)
        x[:n] = self.clips[c].features[s: s + n]
        return torch.from_numpy(x), n

    def batch(self, indices: Sequence[int]) -> tuple[torch.Tensor, torch.Tensor]:
        """Stack items: `(feats (B, window, D), lengths (B,))`."""
        items = [self[int(i)] for i in indices]
        return (torch.stack([x for x, _ in items]),
                torch.tensor([n for _, n in items], dtype=torch.int64))


def iterate_batches(dataset: MotionWindows, batch_size: int, seed: int, epoch: int, skip: int,
                    rank: int = 0, world: int = 1
                    ) -> Iterator[tuple[int, torch.Tensor, torch.Tensor]]:
    """Batches of this rank for one epoch, from batch number `skip` on (exact resume):
    yields `(batch_index, feats, lengths)`. DistributedSampler splits the (seed, epoch)
    permutation between ranks; the last incomplete batch is dropped so every rank runs the
    same number of steps."""
    sampler = torch.utils.data.DistributedSampler(dataset, num_replicas=world, rank=rank,
                                                  shuffle=True, seed=seed, drop_last=True)
    sampler.set_epoch(epoch)
    order = list(sampler)
    for b in range(skip, len(order) // batch_size):
        feats, lengths = dataset.batch(order[b * batch_size:(b + 1) * batch_size])
        yield b, feats, lengths


def batches_per_epoch(dataset: MotionWindows, batch_size: int, world: int = 1) -> int:
    return (len(dataset) // world) // batch_size
