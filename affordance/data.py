"""Stage-1 training data: (crop points, sentence, ground-truth map) from any motion in a scene.

A sample is afford-motion's input and target: the 4 m crop of 8192 scene points around the
motion's pelvis path (`scenes.crop`: recentred to the square's xy centre and the 2nd height
percentile), the crop frame's joints, and `affordance.maps.affordance_map` of the points. Its
sentences: the dataset's instruction and a templated rewrite from the action and the target's
noun ("sit on the chair"; afford-motion trains on such rewrites and keeps the original).

`save_crop` writes one compressed NPZ per crop (points as float16, colours as uint8, the map,
point labels and instances, the target, the sentences and the crop's `Geometry`), so training
reads no mesh and runs no k-d tree; `CropSet` reads a folder of them. Training crops are
jittered (`crop_centre(random_offset=True)`: any square that still contains the path); held-out
crops are centred, as afford-motion evaluates. Filling a cache from a dataset on disk (the
synthetic set of `hsi synth`, the HUMANISE release, afford-motion's files: their readers live in
`hsi.synth.humanise`) is `hsi.synth.crops`' job, one floor up.
"""

from __future__ import annotations

import json
import os
import re
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from affordance.geometry import Geometry
from affordance.maps import affordance_map
from msq_hsi.atomic import atomic_path

TEMPLATES = {"walk": "walk to the {noun}", "sit": "sit on the {noun}",
             "stand up": "stand up from the {noun}", "lie": "lie on the {noun}"}
NUM_POINTS, CROP_SIZE = 8192, 4.0


def noun(label: str) -> str:
    """The words for an instance label: "wooden_table_02" -> "wooden table"."""
    words = re.sub(r"[_\-]+", " ", label.strip().lower())
    return re.sub(r"\s+", " ", re.sub(r"(\s+\d+)+$", "", words)).strip() or "object"


def rewrite(action: str, label: str) -> str:
    """afford-motion's templated rewrite of an instruction: "sit on the chair"."""
    return TEMPLATES.get(action, "walk to the {noun}").format(noun=noun(label))


@dataclass
class Crop:
    """One stage-1 sample in the crop frame: `xyz` (N, 3) m, `rgb` (N, 3) in [0, 1], `label`
    (N,) NYU40, `instance` (N,), `map` (N, 6) in (0, 1], `geometry`, `matrix` (4, 4) scene ->
    crop, the target instance, action and sentences."""

    xyz: np.ndarray
    rgb: np.ndarray
    label: np.ndarray
    instance: np.ndarray
    map: np.ndarray
    geometry: Geometry
    matrix: np.ndarray
    target: int
    action: str
    texts: list[str]
    key: str = ""


def make_crop(scene: Any, joints: np.ndarray, target: int, action: str, texts: Sequence[str], *,
              jitter: bool, seed: int, num_points: int = NUM_POINTS, size: float = CROP_SIZE,
              key: str = "") -> Crop:
    """The crop of `scene` around the pelvis path of `joints` `(T, 22, 3)` (scene frame) and
    its ground-truth map."""

    from scenes.crop import CropWarning, apply_transform, crop_centre, crop_scene

    traj = np.asarray(joints, np.float64)[:, 0, :2]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CropWarning)  # a path wider than 4 m: centred on it
        centre = crop_centre(traj, size, random_offset=jitter, seed=seed)
        points, matrix = crop_scene(scene, centre_xy=centre, size=size, num_points=num_points,
                                    seed=seed)
    local = apply_transform(matrix, np.asarray(joints, np.float64))
    return Crop(points.xyz.astype(np.float32), points.rgb.astype(np.float32),
                points.label.astype(np.int64), points.instance.astype(np.int64),
                affordance_map(points.xyz, local), Geometry.of(points.xyz), matrix,
                int(target), action, list(texts), key)


def save_crop(crop: Crop, path: Path) -> Path:
    arrays = {"xyz": crop.xyz.astype(np.float16), "rgb": np.round(crop.rgb * 255).astype(
        np.uint8), "label": crop.label.astype(np.uint8), "instance": crop.instance.astype(
        np.int16), "map": crop.map.astype(np.float16), "matrix": crop.matrix,
        "meta": np.str_(json.dumps({"target": crop.target, "action": crop.action,
                                    "texts": crop.texts, "key": crop.key}))}
    for name, a in crop.geometry.arrays().items():
        arrays[f"geo_{name}"] = a.astype(np.float16 if name.endswith("_w") else np.int16)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)
    return path


def load_crop(path: str | os.PathLike) -> Crop:
    with np.load(path, allow_pickle=False) as d:
        meta = json.loads(str(d["meta"]))
        geo = Geometry(**{k[4:]: d[k].astype(np.float32 if k.endswith("_w") else np.int64)
                          for k in d.files if k.startswith("geo_")})
        return Crop(d["xyz"].astype(np.float32), d["rgb"].astype(np.float32) / 255.0,
                    d["label"].astype(np.int64), d["instance"].astype(np.int64),
                    d["map"].astype(np.float32), geo, d["matrix"], int(meta["target"]),
                    meta["action"], list(meta["texts"]), meta.get("key", ""))


class CropSet:
    """The cached crops of a folder, as batches of tensors for `affordance.model`."""

    def __init__(self, folder: str | os.PathLike, limit: int | None = None) -> None:
        self.folder = Path(folder)
        self.files = sorted(self.folder.glob("*.npz"))[:limit]
        if not self.files:
            raise FileNotFoundError(f"{self.folder}: no cached crops (*.npz); build them with "
                                    "`python -m hsi.synth.crops dataset=DIR out=DIR`")

    def __len__(self) -> int:
        return len(self.files)

    def crop(self, i: int) -> Crop:
        return load_crop(self.files[i])

    def batches(self, order: Sequence[int], batch_size: int) -> Iterator[list[Crop]]:
        for s in range(0, len(order) - batch_size + 1, batch_size):
            yield [self.crop(i) for i in order[s:s + batch_size]]


def collate(crops: Sequence[Crop], text: Any, pick: Sequence[int] | None = None,
            stats: Any = None) -> dict[str, Any]:
    """Crops -> the model's batch: xyz, rgb, label, map (normalised with `stats` when given),
    geo, sentence / words / words_mask from the text encoder `text` (sentence `pick[i]` of crop
    i; 0 = the dataset's own)."""
    pick = pick or [0] * len(crops)
    sentences = [c.texts[min(p, len(c.texts) - 1)] for c, p in zip(crops, pick, strict=True)]
    sentence, words, mask = text.encode(sentences)
    maps = np.stack([c.map for c in crops])
    return {"xyz": torch.from_numpy(np.stack([c.xyz for c in crops])),
            "rgb": torch.from_numpy(np.stack([c.rgb for c in crops]).astype(np.float32)),
            "label": torch.from_numpy(np.stack([c.label for c in crops])),
            "map": torch.from_numpy(stats.normalise(maps) if stats is not None else maps),
            "geo": Geometry.stack([c.geometry for c in crops]).tensors(),
            "sentence": sentence, "words": words, "words_mask": mask, "texts": sentences}
