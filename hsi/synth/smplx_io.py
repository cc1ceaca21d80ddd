"""SMPL-X motions of the real HUMANISE release: `SmplxParams`, reading and writing its
`motions/<motion_id>.pkl` (`read_humanise_motion`, `write_humanise_motion`) and the SMPL-X forward
pass to 22 joints (`smplx_joints`, `smplx_model_file`). `hsi.synth.humanise` re-exports them.

Layout (Silverster98/HUMANISE: dataset/dataset.md, dataset/re-format.py): a pickled tuple
`(params (L, 159) float32, betas (10,))`, params = transl [0:3], global_orient [3:6] (axis
angle), body_pose [6:69] (21 joints), hand_pose [69:159] (left 45, right 45, no PCA), for the
neutral SMPL-X body at 30 fps.

Safety: a pickle can run code when it is read, so the HUMANISE reader refuses `*.pkl` unless
`allow_pickle=True` names the risk explicitly; even then only numpy arrays and tuples may be
rebuilt (`_NumpyUnpickler`). The SMPL-X forward pass needs the `smplx` package and the user's
model files (`smplx_model_path`), neither shipped here: both give a clear error when missing.
"""

from __future__ import annotations

import os
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from msq_hsi.atomic import atomic_path


class DatasetError(ValueError):
    """A dataset folder or file that does not have the expected format."""


@dataclass
class SmplxParams:
    """A HUMANISE motion's SMPL-X parameters: `(L, 3)` transl and global_orient, `(L, 63)`
    body_pose, `(L, 90)` hand_pose (left 45, right 45), `(B,)` betas."""

    transl: np.ndarray
    global_orient: np.ndarray
    body_pose: np.ndarray
    hand_pose: np.ndarray
    betas: np.ndarray

    @classmethod
    def from_array(cls, params: np.ndarray, betas: np.ndarray) -> SmplxParams:
        p = np.asarray(params, np.float32)
        if p.ndim != 2 or p.shape[1] != 159 or len(p) == 0:
            raise DatasetError(f"HUMANISE params must be (L, 159) (transl 3, orient 3, body 63, "
                               f"hands 90), got {p.shape}")
        b = np.asarray(betas, np.float32).reshape(-1)
        return cls(p[:, :3], p[:, 3:6], p[:, 6:69], p[:, 69:], b)

    def to_array(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.concatenate([self.transl, self.global_orient, self.body_pose,
                                self.hand_pose], axis=1).astype(np.float32),
                self.betas.astype(np.float32))


class _NumpyUnpickler(pickle.Unpickler):
    """Rebuilds only numpy arrays, dtypes and builtin containers: anything else is refused.
    The numpy.core names are numpy 1.x's (the release was pickled with it)."""

    _ALLOWED = {("numpy.core.multiarray", "_reconstruct"), ("numpy._core.multiarray",
                                                             "_reconstruct"),
                ("numpy.core.multiarray", "scalar"), ("numpy._core.multiarray", "scalar"),
                ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),
                ("numpy", "ndarray"), ("numpy", "dtype"),
                ("_codecs", "encode")}  # how protocol-2 pickles store bytes

    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in self._ALLOWED:
            raise DatasetError(f"refusing to unpickle {module}.{name}: a HUMANISE motion holds "
                               f"only numpy arrays")
        return super().find_class(module, name)


def read_humanise_motion(path: str | os.PathLike, *, allow_pickle: bool = False) -> SmplxParams:
    """SMPL-X parameters of a HUMANISE `motions/<id>.pkl`. Unpickling can run code stored in
    the file, so it happens only with `allow_pickle=True` (and then only numpy arrays)."""
    path = Path(path)
    if not allow_pickle:
        raise DatasetError(f"{path} is a Python pickle; reading it can run code from the file. "
                           f"Pass allow_pickle=True only for files you trust (HUMANISE's "
                           f"release), or use afford-motion's motions_pos/*.npy instead")
    if not path.is_file():
        raise FileNotFoundError(f"HUMANISE motion not found: {path}")
    with open(path, "rb") as fh:
        data = _NumpyUnpickler(fh).load()
    if not (isinstance(data, tuple | list) and len(data) == 2):
        raise DatasetError(f"{path}: expected a (params (L, 159), betas (10,)) tuple, got "
                           f"{type(data).__name__}")
    return SmplxParams.from_array(*data)


def write_humanise_motion(path: str | os.PathLike, params: SmplxParams) -> Path:
    """`motions/<id>.pkl` in HUMANISE's re-format layout (a pickled (params, betas) tuple)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        pickle.dump(params.to_array(), fh)
    return Path(path)


def _import_smplx() -> Any:
    try:
        import smplx
    except ImportError:
        raise DatasetError("HUMANISE motions are SMPL-X parameters: turning them into joints "
                           "needs the `smplx` package (pip install smplx; not a dependency of "
                           "this project) and the SMPL-X model files") from None
    return smplx


def smplx_model_file(model_path: str | os.PathLike | None, gender: str = "neutral") -> Path:
    """The SMPL-X model file: `model_path` itself, or `SMPLX_<GENDER>.npz|.pkl` in it or in its
    `smplx/` folder. FileNotFoundError says where it looked."""
    if model_path is None:
        raise DatasetError("smplx_model_path is needed: the folder holding smplx/SMPLX_NEUTRAL.npz"
                           " (download from https://smpl-x.is.tue.mpg.de, licence required)")
    base = Path(model_path)
    if base.is_file():
        return base
    names = [f"SMPLX_{gender.upper()}.{ext}" for ext in ("npz", "pkl")]
    tried = [folder / n for folder in (base, base / "smplx") for n in names]
    for f in tried:
        if f.is_file():
            return f
    raise FileNotFoundError(f"SMPL-X model not found; tried {', '.join(map(str, tried))}")


def smplx_joints(params: SmplxParams, model_path: str | os.PathLike | None, *,
                 gender: str = "neutral", zero_betas: bool = False, batch: int = 512
                 ) -> np.ndarray:
    """Joints `(L, 22, 3)` float32 (SMPL-X body joints 0..21, the SMPL order) of `params`
    through `smplx` with the model at `model_path`. `zero_betas`: afford-motion's convention."""
    smplx = _import_smplx()
    import torch

    file = smplx_model_file(model_path, gender)
    n_frames, n_betas = len(params.transl), len(params.betas)
    size = min(batch, n_frames)
    # smplx sizes its landmark buffers by the batch_size it was created with, so every call
    # gets exactly `size` rows: the last chunk is padded with its last frame, then cropped
    model = smplx.create(str(file), model_type="smplx", gender=gender, ext=file.suffix[1:],
                         use_pca=False, num_betas=n_betas, batch_size=size)
    betas = np.zeros(n_betas, np.float32) if zero_betas else params.betas
    n_expr = int(getattr(model, "num_expression_coeffs", 10))

    def rows(a: np.ndarray, s: int) -> torch.Tensor:
        part = a[s:s + size]
        part = np.concatenate([part, np.repeat(part[-1:], size - len(part), 0)])
        return torch.as_tensor(np.ascontiguousarray(part), dtype=torch.float32)

    out = []
    with torch.no_grad():
        for s in range(0, n_frames, size):
            zeros = torch.zeros(size, 3)
            res = model(transl=rows(params.transl, s), global_orient=rows(params.global_orient, s),
                        body_pose=rows(params.body_pose, s),
                        betas=torch.as_tensor(np.tile(betas, (size, 1))),
                        left_hand_pose=rows(params.hand_pose[:, :45], s),
                        right_hand_pose=rows(params.hand_pose[:, 45:], s), jaw_pose=zeros,
                        leye_pose=zeros, reye_pose=zeros, expression=torch.zeros(size, n_expr))
            out.append(res.joints[:min(size, n_frames - s), :22].detach().cpu().numpy())
    return np.concatenate(out).astype(np.float32)


__all__ = ["DatasetError", "SmplxParams", "read_humanise_motion", "smplx_joints",
           "smplx_model_file", "write_humanise_motion"]
