"""One entry point for every motion file the project reads: Motion NPZ, BVH, CMU AMC, and a
HumanML3D `.npy` (a `new_joints/` file `(T, 22, 3)`, y-up metres, or a `new_joint_vecs/` file
`(T, 263)` of h3d263 features; both at HumanML3D's 20 fps unless `fps=` says otherwise)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from msq.io.asf_amc import load_asf_amc
from msq.io.bvh import load_bvh
from msq.motion import Motion, MotionError, validate_fps
from msq_hsi.npz import NumpyFileError, load_npy

FORMATS = (".npz", ".bvh", ".amc", ".npy")


def _read_npy(path: Path, fps: float | None) -> Motion:
    from msq.axes import yup_to_zup
    from msq.io.humanml3d import FPS, HumanML3DError, _load_npy

    try:
        arr = load_npy(path, "a HumanML3D (T, 22, 3) joints or (T, 263) features array")
    except NumpyFileError as err:
        raise MotionError(str(err)) from None
    rate = float(fps or FPS)
    try:
        if arr.ndim == 3:
            joints = yup_to_zup(_load_npy(path, (None, 22, 3)).astype(np.float32))
            source = "humanml3d new_joints"
        elif arr.ndim == 2 and arr.shape[1] == 263:
            from msq.representation import get_representation

            feats = _load_npy(path, (None, 263)).astype(np.float32)
            joints = get_representation("h3d263", fps=rate).decode(feats)
            source = "humanml3d new_joint_vecs"
        else:
            raise MotionError(f"{path}: a .npy motion is a HumanML3D (T, 22, 3) joints or "
                              f"(T, 263) features array, got shape {arr.shape}")
    except HumanML3DError as err:
        raise MotionError(str(err)) from None
    return Motion(joints=joints, fps=rate, text="", meta={"source": str(path), "format": source})


def read_motion(path: str | Path, *, asf: str | None = None, rig: str | None = None,
                fps: float | None = None) -> Motion:
    """A `Motion` from a .npz, .bvh, .npy (HumanML3D) or (with `asf`) .amc file."""
    path = Path(path)
    suffix = path.suffix.lower()
    if fps is not None:
        fps = validate_fps(fps, where=f"fps={fps:g} for {path}")
    if suffix not in FORMATS:
        raise ValueError(f"{path}: unknown motion format {suffix or '(no suffix)'!r}; expected "
                         f"one of {', '.join(FORMATS)}")
    if not path.is_file():
        raise FileNotFoundError(f"motion file not found: {path}")
    if suffix == ".npz":
        motion = Motion.load(path, fps=fps)
        return motion.copy(fps=fps) if fps else motion
    if suffix == ".bvh":
        return load_bvh(path, rig=rig, fps=fps)
    if suffix == ".npy":
        return _read_npy(path, fps)
    if asf is None:
        raise ValueError(f"{path} is an AMC file: pass its skeleton with asf=FILE.asf")
    return load_asf_amc(asf, path, **({"fps": fps} if fps else {}))
