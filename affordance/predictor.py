"""`AffordancePredictor`: a trained stage-1 model as a tool (load, check inputs, predict maps).

    model = AffordancePredictor.from_pretrained("checkpoints/affordance")
    amap = model.predict(crop_points, "sit on the chair")     # (N, 6) in [0, 1], JOINTS order

A checkpoint folder (format "msq-affordance", `msq.checkpoint`): `config.json` with the network
config (`AffordanceConfig`), the map statistics the targets were normalised with (`MapStats`),
the text model and training notes, and `model.safetensors`.

Input checks (each a clear error, nothing computed): points must be finite; rgb in [0, 1] (a
crop whose colours reach past 1 looks like 0-255 and is refused with the fix); a crop with fewer
than `NUM_POINTS` (8192) points is resampled to 8192 with a `CropResampleWarning` (every point
once, the rest drawn again at random, as `scenes.crop` does), and one with fewer than
`MIN_POINTS` (1024) is refused: the 512 level-1 centres would see almost no neighbourhood.
The instruction must not be empty. Predicted maps are clipped to [0, 1] after denormalising.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Sequence
from dataclasses import fields
from pathlib import Path
from typing import Any

import numpy as np
import torch

from affordance.geometry import Geometry
from affordance.maps import MapStats
from affordance.model import AffordanceConfig, AffordanceNet, predict
from msq.checkpoint import (
    CheckpointError,
    FolderFormat,
    build,
    load_weights,
    read_config,
    read_section,
    save_pretrained,
)

FORMAT = FolderFormat("msq-affordance", "affordance model",
                      "an affordance model folder holds config.json and model.safetensors")
NUM_POINTS, MIN_POINTS = 8192, 1024


class AffordanceInputError(ValueError):
    """Crop points or an instruction the model cannot take."""


class CropResampleWarning(UserWarning):
    """The crop had fewer points than the model's input and was resampled."""


def check_crop(xyz: Any, rgb: Any, label: Any = None, seed: int = 0
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Validated float32 xyz (N, 3), rgb (N, 3) in [0, 1] and int64 labels, resampled to
    `NUM_POINTS` when fewer (module docstring)."""
    xyz, rgb = np.asarray(xyz, np.float32), np.asarray(rgb, np.float32)
    if xyz.ndim != 2 or xyz.shape[1] != 3:
        raise AffordanceInputError(f"points: expected (N, 3) xyz, got shape {xyz.shape}")
    if rgb.shape != xyz.shape:
        raise AffordanceInputError(f"rgb: expected shape {xyz.shape}, got {rgb.shape}")
    for name, a in (("points", xyz), ("rgb", rgb)):
        if not np.isfinite(a).all():
            bad = int(np.flatnonzero(~np.isfinite(a).all(1))[0])
            raise AffordanceInputError(f"{name}: NaN or inf at point {bad}")
    if rgb.max(initial=0.0) > 1.0 + 1e-6 or rgb.min(initial=0.0) < -1e-6:
        hint = "; the values look like 0-255: divide by 255" if rgb.max() > 1.5 else ""
        raise AffordanceInputError(f"rgb: expected colours in [0, 1], found "
                                   f"{rgb.min():.3g}..{rgb.max():.3g}{hint}")
    lab = None if label is None else np.asarray(label, np.int64)
    if lab is not None and lab.shape != (len(xyz),):
        raise AffordanceInputError(f"labels: expected ({len(xyz)},), got {lab.shape}")
    n = len(xyz)
    if n < MIN_POINTS:
        raise AffordanceInputError(f"the crop has {n} points; at least {MIN_POINTS} are needed "
                                   f"(the model reads {NUM_POINTS})")
    if n < NUM_POINTS:
        warnings.warn(f"the crop has {n} points; resampled to {NUM_POINTS} (each point once, "
                      f"{NUM_POINTS - n} drawn again)", CropResampleWarning, stacklevel=3)
        rng = np.random.default_rng(seed)
        idx = np.sort(np.concatenate([np.arange(n), rng.choice(n, NUM_POINTS - n)]))
        xyz, rgb = xyz[idx], rgb[idx]
        lab = None if lab is None else lab[idx]
    return xyz, rgb, lab


class AffordancePredictor:
    """A trained network with its map statistics and text encoder (module docstring)."""

    def __init__(self, net: AffordanceNet, stats: MapStats, text_model: str | None = None,
                 meta: dict | None = None) -> None:
        self.net = net.eval()
        self.stats = stats
        self.text_model = text_model
        self.meta = dict(meta or {})

    # -- files --------------------------------------------------------------------------------
    def save_pretrained(self, directory: str | os.PathLike) -> Path:
        payload = {"config": self.net.cfg.to_dict(), "map_stats": self.stats.to_dict(),
                   "text_model": self.text_model, "meta": self.meta,
                   "num_parameters": self.net.num_parameters()}
        return save_pretrained(directory, FORMAT, payload, {"model": self.net})

    @classmethod
    def from_pretrained(cls, directory: str | os.PathLike) -> AffordancePredictor:
        directory = Path(directory)
        payload = read_config(directory, FORMAT, known_keys={
            "config", "map_stats", "text_model", "meta", "num_parameters"})
        cfg_path = directory / "config.json"
        section = read_section(payload, "config", {f.name for f in fields(AffordanceConfig)},
                               cfg_path)
        net = build(cfg_path, lambda: AffordanceNet(AffordanceConfig.from_dict(section)))
        try:
            stats = MapStats.from_dict(payload.get("map_stats") or {})
        except (KeyError, ValueError) as err:
            raise CheckpointError(f"{cfg_path}: map_stats: {err}") from None
        load_weights(directory, "model", net, FORMAT)
        return cls(net, stats, payload.get("text_model"), payload.get("meta") or {})

    # -- prediction ---------------------------------------------------------------------------
    def _text(self, texts: Sequence[str]):
        from msq.tasks.common import text_encoder

        for i, t in enumerate(texts):
            if not isinstance(t, str) or not t.strip():
                raise AffordanceInputError(f"instruction {i} is empty: say what the person "
                                           "should do, e.g. \"sit on the chair\"")
        enc = text_encoder(self.text_model)
        if enc.dim != self.net.cfg.text_dim:
            raise CheckpointError(f"text encoder {enc.path} gives {enc.dim}-d embeddings; the "
                                  f"model was trained with {self.net.cfg.text_dim}")
        return enc.encode(list(texts))

    def predict_batch(self, xyz: Sequence[np.ndarray], rgb: Sequence[np.ndarray],
                      texts: Sequence[str], labels: Sequence[np.ndarray] | None = None, *,
                      geometry: Sequence[Geometry] | None = None, text: bool = True,
                      seed: int = 0) -> np.ndarray:
        """Maps `(B, N, 6)` in [0, 1] of B crops (crop frame) and their instructions;
        `text=False` predicts without the text (the learned null sentence)."""
        if len(xyz) != len(texts) or len(rgb) != len(xyz):
            raise AffordanceInputError(f"{len(xyz)} crops, {len(rgb)} colour arrays and "
                                       f"{len(texts)} instructions: give one of each per crop")
        labels = labels if labels is not None else [None] * len(xyz)
        checked = [check_crop(x, c, lab, seed) for x, c, lab in zip(xyz, rgb, labels,
                                                                     strict=True)]
        if self.net.cfg.semantic and any(c[2] is None for c in checked):
            raise AffordanceInputError("this model reads point labels (NYU40 ids): pass labels")
        geos = list(geometry) if geometry is not None else [Geometry.of(c[0]) for c in checked]
        sentence, words, mask = self._text(texts)
        xs = torch.from_numpy(np.stack([c[0] for c in checked]))
        cs = torch.from_numpy(np.stack([c[1] for c in checked]))
        lab = torch.from_numpy(np.stack([c[2] for c in checked])) if self.net.cfg.semantic \
            else None
        out = predict(self.net, xs, cs, Geometry.stack(geos).tensors(), sentence, words, mask,
                      lab, text=text, seed=seed)
        return np.clip(self.stats.denormalise(out.numpy()), 0.0, 1.0)

    def predict(self, points: Any, text: str, *, text_blind: bool = False, seed: int = 0
                ) -> np.ndarray:
        """The map `(N, 6)` of one crop (`scenes.points.ScenePoints` in the crop frame)."""
        return self.predict_batch([points.xyz], [points.rgb], [text], [points.label],
                                  text=not text_blind, seed=seed)[0]
