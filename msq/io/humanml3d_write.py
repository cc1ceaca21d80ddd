"""Write HumanML3D dataset folders in the released layout (see msq.io.humanml3d for the layout
and the reader); used by tests and to export this project's own data in that format."""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from msq.axes import zup_to_yup
from msq.io.humanml3d import (
    FEATURES_DIR,
    JOINTS_DIR,
    NUM_FEATURES,
    TEXTS_DIR,
    Caption,
    HumanML3DError,
    HumanML3DSample,
)
from msq.motion import MotionError, validate_joints
from msq_hsi.atomic import atomic_path, write_atomic


def _save_npy(path: Path, arr: np.ndarray) -> None:
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.save(fh, arr, allow_pickle=False)


def _save_text(path: Path, text: str) -> None:
    write_atomic(path, text)


def _check_id(cid: Any) -> str:
    if not isinstance(cid, str) or not cid or cid != cid.strip() or any(
            c in cid for c in "/\\#\n\r\t ") or cid.startswith("."):
        raise HumanML3DError(f"bad clip id {cid!r}: must be a non-empty file stem without "
                             "spaces, '/' or '#'")
    return cid


def write_humanml3d(root: str | os.PathLike, samples: Iterable[HumanML3DSample],
                    splits: dict[str, Sequence[str]] | None = None,
                    mean: np.ndarray | None = None, std: np.ndarray | None = None) -> Path:
    """Write `samples` as a HumanML3D folder (every file atomically); returns the root.

    Each sample needs `id`, `features` (T, 263) (written as given, float32), `joints`
    (T, 22, 3) metres z-up (written y-up) and `captions` (`Caption` or plain str = whole clip).
    `splits` maps a split name to ids (default {"all": every id written}); ids must be among
    the samples or already in the folder. `mean`/`std` `(263,)` go to Mean.npy / Std.npy.
    """
    root = Path(root)
    for d in (FEATURES_DIR, JOINTS_DIR, TEXTS_DIR):
        (root / d).mkdir(parents=True, exist_ok=True)
    written: dict[str, None] = {}  # ordered set
    for s in samples:
        cid = _check_id(s.id)
        if cid in written:
            raise HumanML3DError(f"clip id {cid!r} given twice")
        if getattr(s, "is_segment", False):
            raise HumanML3DError(f"{cid}: sample is a sub-clip {s.frames} whose captions refer "
                                 "to the whole clip; write HumanML3D.clip(id) instead")
        feats = np.asarray(s.features)
        if feats.ndim != 2 or feats.shape[1] != NUM_FEATURES or not len(feats) or \
                not np.issubdtype(feats.dtype, np.floating) or not np.isfinite(feats).all():
            raise HumanML3DError(f"{cid}: features must be finite float (T, {NUM_FEATURES}), "
                                 f"T > 0; got {feats.shape} {feats.dtype}")
        try:
            joints = validate_joints(s.joints, where=f"{cid}: joints")
        except MotionError as err:
            raise HumanML3DError(str(err)) from None
        if len(joints) != len(feats):
            raise HumanML3DError(f"{cid}: features have {len(feats)} frames, joints {len(joints)}")
        caps = [Caption(c) if isinstance(c, str) else c for c in s.captions]
        if not caps:
            raise HumanML3DError(f"{cid}: needs at least one caption (readers skip clips without)")
        lines = "".join(c.to_line() + "\n" for c in caps)  # validates before anything is written
        _save_npy(root / FEATURES_DIR / f"{cid}.npy", feats.astype(np.float32, copy=False))
        _save_npy(root / JOINTS_DIR / f"{cid}.npy", zup_to_yup(joints).astype(np.float32))
        _save_text(root / TEXTS_DIR / f"{cid}.txt", lines)
        written[cid] = None
    for name, ids in (splits if splits is not None else {"all": list(written)}).items():
        _check_id(name)
        ids = [str(i) for i in ids]
        unknown = [i for i in ids if i not in written
                   and not (root / FEATURES_DIR / f"{i}.npy").is_file()]
        if unknown:
            raise HumanML3DError(f"split {name!r}: unknown id(s) {unknown[:5]} "
                                 f"({len(unknown)} in all)")
        _save_text(root / f"{name}.txt", "".join(f"{i}\n" for i in ids))
    for fname, arr in (("Mean.npy", mean), ("Std.npy", std)):
        if arr is not None:
            arr = np.asarray(arr, dtype=np.float32)
            if arr.shape != (NUM_FEATURES,) or not np.isfinite(arr).all():
                raise HumanML3DError(f"{fname}: expected finite ({NUM_FEATURES},), got {arr.shape}")
            _save_npy(root / fname, arr)
    return root
