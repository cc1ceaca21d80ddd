"""Held-out data of the motion-task table (`msq.eval.tasks`): captioned windows and edit
triplets, resampled to the model's 20 fps and cut to a bundle's longest window."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from msq.representation import get_representation


@dataclass
class HeldOut:
    """Held-out windows at 20 fps: `feats[i] (T_i, 263)`, `joints[i] (T_i + 1, 22, 3)` in the
    window's own frame (z-up), `texts[i]` its canonical caption."""

    names: list[str]
    texts: list[str]
    feats: list[np.ndarray]
    joints: list[np.ndarray]

    @property
    def lengths(self) -> np.ndarray:
        return np.array([len(f) for f in self.feats], np.int64)


def load_heldout(folder: str, limit: int | None = None, max_frames: int = 196,
                 fps: float = 20.0) -> HeldOut:
    """Captioned windows of `folder` (sorted by name; first `limit`) resampled to `fps`, cut to
    `max_frames` joint frames (a bundle's longest window, which trajectory control needs)."""
    from msq.train.data import load_motion_folder

    rep, out = get_representation("h3d263", fps=fps), HeldOut([], [], [], [])
    for m in load_motion_folder(folder, limit, "tools/make_caption_corpus.py"):
        caps = [c.strip() for c in m.text.split("\n") if c.strip()]
        joints = m.resample(fps).joints[:max_frames]
        if not caps or len(joints) < 9:
            continue
        out.names.append(str(m.meta.get("name", "")))
        out.texts.append(caps[0])
        out.joints.append(joints)
        out.feats.append(rep.encode(joints).astype(np.float32))
    if len(out.feats) < 2:
        raise ValueError(f"{folder}: {len(out.feats)} captioned motions of >= 9 frames; the "
                         "table needs at least 2")
    return out


def load_triplets(folder: str, limit: int | None = None, max_frames: int = 196,
                  fps: float = 20.0) -> tuple[list[np.ndarray], list[np.ndarray], list[str]]:
    """Edit triplets -> (source joints, target joints at `fps`, canonical edit texts)."""
    from msq.motion import Motion

    paths = sorted(Path(folder).glob("*.npz"))[:limit]
    src, tgt, texts = [], [], []
    for p in paths:
        with np.load(p, allow_pickle=False) as d:
            missing = {"source_joints", "target_joints", "fps", "text"} - set(d.files)
            if missing:
                raise ValueError(f"{p}: missing {sorted(missing)}; an edit triplet has "
                                 "source_joints, target_joints, fps, text")
            rate, text = float(d["fps"]), str(d["text"]).split("\n")[0].strip()
            a, b = d["source_joints"], d["target_joints"]
        src.append(Motion(a, rate).resample(fps).joints[:max_frames])
        tgt.append(Motion(b, rate).resample(fps).joints[:max_frames])
        texts.append(text)
    if len(src) < 2:
        raise ValueError(f"{folder}: {len(src)} edit triplets; the table needs at least 2")
    return src, tgt, texts


def subset(held: HeldOut, n: int | None) -> HeldOut:
    """The first `n` windows (None = all)."""
    k = len(held.texts) if n is None else min(n, len(held.texts))
    return HeldOut(held.names[:k], held.texts[:k], held.feats[:k], held.joints[:k])
