"""Stage 2's training pairs: (MSQ token ids, captions, the crop in the motion's start frame with
its ground-truth and predicted affordance maps).

    scene_pairs(crops, dataset, tokenizer, cache, predictor) -> ScenePairs
    ScenePairs.batch(indices, predicted) -> SceneBatch

Each cached crop (`python -m hsi.synth.crops`: one per dataset motion, named
`<motion_id>_<k>.npz`) is joined with its motion from the dataset (`hsi.synth.humanise`
readers: the synthetic set, afford-motion's files, HUMANISE), which is resampled to the
tokenizer's rate and tokenized; the crop's points go to the motion's start frame
(`hsi.stage2.frames`); stage 1 predicts a map for the crop from its instruction, so training
can show the model a `predicted_share` of predicted maps (what it gets at generation). Captions:
the crop's sentences (the instruction and afford-motion's templated rewrite).

One NPZ cache (no pickle) per folder under `cache_dir`, keyed by the tokenizer, the crop files,
the dataset and the stage-1 model; a resumed run builds nothing.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from msq.motion import Motion
from msq.tokenizer import MSQTokenizer
from msq.train.tokens import TokenBatch, TokenPairs, embed_texts, tokenize, tokenizer_digest
from msq_hsi.atomic import atomic_path

GEO_KEYS = ("centres1", "groups1", "centres2", "groups2")   # what AffordanceTokens reads


@dataclass
class SceneBatch:
    """A training batch: the token pairs and the crops' inputs to `AffordanceTokens`."""

    tokens: TokenBatch
    xyz: Tensor              # (B, N, 3) start frame
    rgb: Tensor              # (B, N, 3) in [0, 1]
    amap: Tensor             # (B, N, 6) in [0, 1] (ground truth or predicted, per sample)
    geo: dict[str, Tensor]   # GEO_KEYS, (B, ...) int64

    def __len__(self) -> int:
        return len(self.tokens.frames)


class ScenePairs(torch.utils.data.Dataset):
    """(crop, caption) pairs: `TokenPairs` over the crops' motions plus the crops' arrays."""

    def __init__(self, tokens: TokenPairs, arrays: dict[str, np.ndarray], names: list[str]
                 ) -> None:
        self.tokens, self.arrays, self.names = tokens, arrays, names
        self.has_predicted = "pred" in arrays

    def __len__(self) -> int:
        return len(self.tokens)

    @property
    def num_clips(self) -> int:
        return self.tokens.num_clips

    def batch(self, indices: Any, predicted: Any = None) -> SceneBatch:
        """Pairs `indices`; `predicted` (B,) bool picks the predicted map per sample."""
        clips = [self.tokens.pairs[int(i)][0] for i in indices]
        a = self.arrays
        amap = a["gt"][clips].astype(np.float32)
        if predicted is not None and self.has_predicted:
            use = np.asarray(predicted, bool)
            amap[use] = a["pred"][np.asarray(clips)[use]].astype(np.float32)
        return SceneBatch(self.tokens.batch(indices),
                          torch.from_numpy(a["xyz"][clips].astype(np.float32)),
                          torch.from_numpy(a["rgb"][clips].astype(np.float32) / 255.0),
                          torch.from_numpy(amap),
                          {k: torch.from_numpy(a[f"geo_{k}"][clips].astype(np.int64))
                           for k in GEO_KEYS})


def _digest(*parts: object) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _motions(dataset: str, fmt: str, splits: tuple[str, ...], **readers: Any) -> dict[str, Any]:
    from hsi.synth.humanise import shared_dataset

    index: dict[str, Any] = {}
    for split in splits:
        try:
            ds = shared_dataset(dataset, fmt, split, **readers)
        except (FileNotFoundError, ValueError):
            continue  # the real sets have no val split
        for i, ann in enumerate(ds.annotations):
            index[ann.motion_id] = (ds, i)
    return index


def _build(files: list[Path], motions: dict[str, Any], tokenizer: MSQTokenizer,
           predictor: Any, batch: int = 16) -> tuple[dict[str, np.ndarray], list, list[str]]:
    from affordance.data import load_crop
    from hsi.stage2.frames import motion_frame
    from scenes.crop import apply_transform

    rep = tokenizer.representation
    rows: dict[str, list[np.ndarray]] = {"xyz": [], "rgb": [], "gt": [], "pred": [],
                                         **{f"geo_{k}": [] for k in GEO_KEYS}}
    feats, caps, names, pending = [], [], [], []

    def flush() -> None:
        if predictor is not None and pending:
            rows["pred"].extend(m.astype(np.float16) for m in predictor.predict_batch(
                [c.xyz for c in pending], [c.rgb for c in pending],
                [c.texts[0] for c in pending], [c.label for c in pending],
                geometry=[c.geometry for c in pending]))
        pending.clear()

    for path in files:
        crop = load_crop(path)
        key = crop.key or path.stem.rsplit("_", 1)[0]
        if key not in motions:
            raise KeyError(f"{path}: motion {key!r} is not in the dataset (the crops were built "
                           "from another dataset)")
        ds, i = motions[key]
        sample = ds[i]
        j = Motion(sample.motion.joints, sample.motion.fps).resample(tokenizer.fps).joints
        if len(j) < tokenizer.downsample + 2:
            continue
        frame = motion_frame(j, rep.canonicalize(j)) @ np.linalg.inv(crop.matrix)
        feats.append(rep.encode(j).astype(np.float32))
        caps.append(list(crop.texts))
        names.append(path.stem)
        rows["xyz"].append(apply_transform(frame, crop.xyz).astype(np.float16))
        rows["rgb"].append(np.round(crop.rgb * 255).astype(np.uint8))
        rows["gt"].append(crop.map.astype(np.float16))
        for k in GEO_KEYS:
            rows[f"geo_{k}"].append(getattr(crop.geometry, k).astype(np.int16))
        pending.append(crop)
        if len(pending) == batch:
            flush()
    flush()
    if predictor is None:
        rows.pop("pred")
    arrays = {k: np.stack(v) for k, v in rows.items()}
    return arrays, [feats, caps], names


def scene_pairs(crops: str | Path, dataset: str, tokenizer: MSQTokenizer, cache_dir: str | Path,
                predictor: Any = None, predictor_key: str = "", *, fmt: str = "auto",
                text_model: str | None = None, words: bool = True, limit: int | None = None,
                readers: dict[str, Any] | None = None) -> ScenePairs:
    """Build (or load from the cache) the pairs of one crop folder (module docstring)."""
    files = sorted(Path(crops).glob("*.npz"))[:limit]
    if not files:
        raise FileNotFoundError(f"{crops}: no cached crops (*.npz); build them with "
                                "`python -m hsi.synth.crops dataset=DIR out=DIR`")
    cache_dir = Path(cache_dir)
    key = _digest(tokenizer_digest(tokenizer), [(p.name, p.stat().st_size) for p in files],
                  str(Path(dataset).resolve()), predictor_key, predictor is not None)
    path = cache_dir / f"scene-{key}.npz"
    if path.is_file():
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if not k.startswith(("ids_", "meta"))}
            ids = [z[f"ids_{s}"] for s in range(tokenizer.num_scales)]
            meta = json.loads(str(z["meta"]))
    else:
        motions = _motions(dataset, fmt, ("train", "val", "test"), **(readers or {}))
        arrays, (feats, caps), names = _build(files, motions, tokenizer, predictor)
        ids = tokenize(tokenizer, feats)
        meta = {"frames": [len(f) for f in feats], "captions": caps, "names": names}
        cache_dir.mkdir(parents=True, exist_ok=True)
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, meta=np.str_(json.dumps(meta)), **arrays,
                     **{f"ids_{s}": t for s, t in enumerate(ids)})
    caps = meta["captions"]
    texts = list(dict.fromkeys(t for cs in caps for t in cs))
    where = {t: i for i, t in enumerate(texts)}
    bank = embed_texts(texts, text_model, words, cache_dir)
    tokens = TokenPairs(ids, np.asarray(meta["frames"], np.int64),
                        [[where[t] for t in cs] for cs in caps], bank)
    return ScenePairs(tokens, arrays, list(meta["names"]))
