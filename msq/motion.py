"""`Motion`: joint positions of one take on the SMPL 22-joint skeleton, and its NPZ file format.

Every tool in the project that writes motion writes this NPZ: keys `joints` `(T, 22, 3)` float32
metres z-up, `fps` (scalar float), `text` (str, may be empty) and `meta` (a JSON string). Loading
never unpickles (`allow_pickle=False`).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from msq.skeleton import NUM_JOINTS
from msq_hsi.atomic import atomic_path
from msq_hsi.npz import NumpyFileError, open_npz


class MotionError(ValueError):
    """A motion array or file that does not meet the `Motion` contract."""


def validate_joints(joints: Any, *, where: str = "joints") -> np.ndarray:
    """Return `joints` as float32 `(T, 22, 3)` or raise `MotionError` saying what is wrong."""
    arr = np.asarray(joints)
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
        raise MotionError(f"{where}: expected a numeric array, got dtype {arr.dtype}")
    if arr.ndim != 3 or arr.shape[1:] != (NUM_JOINTS, 3):
        raise MotionError(
            f"{where}: expected shape (T, {NUM_JOINTS}, 3) in SMPL joint order, got {arr.shape}"
        )
    if arr.shape[0] == 0:
        raise MotionError(f"{where}: the motion has zero frames")
    finite = np.isfinite(arr)
    if not finite.all():
        bad = np.argwhere(~finite.all(axis=(1, 2)))[:, 0]
        raise MotionError(
            f"{where}: {len(bad)} frame(s) contain NaN or inf, first at frame {int(bad[0])}"
        )
    return arr.astype(np.float32, copy=False)


def validate_fps(fps: Any, *, where: str = "fps") -> float:
    try:
        value = float(fps)
    except (TypeError, ValueError):
        value = float("nan")
    if not np.isfinite(value) or value <= 0:
        raise MotionError(f"{where}: expected a positive number of frames per second, got {fps!r}")
    return value


@dataclass
class Motion:
    """One motion: `joints` `(T, 22, 3)` float32, metres, z-up world frame, SMPL joint order.

    `text` is an optional description; `meta` holds JSON-serialisable provenance (source file,
    take id, unit scale, ...).
    """

    joints: np.ndarray
    fps: float
    text: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.joints = validate_joints(self.joints)
        self.fps = validate_fps(self.fps)
        if not isinstance(self.text, str):
            raise MotionError(f"text: expected a string, got {type(self.text).__name__}")
        try:
            json.dumps(self.meta)
        except TypeError as err:
            raise MotionError(f"meta: must be JSON-serialisable ({err})") from None

    # -- basic properties -------------------------------------------------------------------
    @property
    def num_frames(self) -> int:
        return int(self.joints.shape[0])

    def __len__(self) -> int:
        return self.num_frames

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) / self.fps

    @property
    def times(self) -> np.ndarray:
        """Frame time stamps `(T,)` in seconds."""
        return np.arange(self.num_frames) / self.fps

    def __repr__(self) -> str:
        text = f", text={self.text!r}" if self.text else ""
        return f"Motion(frames={self.num_frames}, fps={self.fps:g}, {self.duration:.2f} s{text})"

    def copy(self, **changes: Any) -> Motion:
        fields = dict(joints=self.joints.copy(), fps=self.fps, text=self.text,
                      meta=json.loads(json.dumps(self.meta)))
        fields.update(changes)
        return Motion(**fields)

    # -- time ---------------------------------------------------------------------------------
    def slice(self, start: int = 0, stop: int | None = None) -> Motion:
        """Frames `[start, stop)`, like Python slicing."""
        joints = self.joints[start:stop]
        if len(joints) == 0:
            raise MotionError(
                f"slice({start}, {stop}) of a {self.num_frames}-frame motion is empty"
            )
        return self.copy(joints=joints.copy())

    def resample(self, fps: float) -> Motion:
        """The same motion sampled at `fps`, by linear interpolation of every joint over time.

        The new frames sit at t = k / fps for k = 0 .. floor(duration * fps), so the duration is
        kept up to one new frame period; upsampling and non-integer ratios are supported.
        """
        fps = validate_fps(fps, where="resample(fps)")
        if abs(fps - self.fps) < 1e-9:
            return self.copy()
        n_new = int(np.floor(self.duration * fps + 1e-6)) + 1
        t_new = np.arange(n_new) / fps
        src = t_new * self.fps  # fractional source frame index
        i0 = np.clip(np.floor(src).astype(np.int64), 0, self.num_frames - 1)
        i1 = np.minimum(i0 + 1, self.num_frames - 1)
        w = (src - i0).astype(np.float32)[:, None, None]
        joints = (1.0 - w) * self.joints[i0] + w * self.joints[i1]
        meta = dict(self.meta, resampled_from_fps=self.fps)
        return Motion(joints=joints, fps=fps, text=self.text, meta=meta)

    # -- file format --------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write the NPZ atomically (temporary name in the same folder, then rename)."""
        path = Path(path)
        if path.suffix.lower() != ".npz":  # "UP.NPZ" is kept as it is
            path = path.with_name(path.name + ".npz")
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                joints=self.joints.astype(np.float32),
                fps=np.float64(self.fps),
                text=np.str_(self.text),
                meta=np.str_(json.dumps(self.meta)),
            )
        return path

    @classmethod
    def load(cls, path: str | os.PathLike, fps: float | None = None) -> Motion:
        """Read a Motion NPZ; raises `MotionError` naming the file and what is missing or wrong.
        `fps`: the frame rate of a file that stores none (a bare `joints` array); a stored rate
        is kept (`Motion.copy(fps=...)` relabels it)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"motion file not found: {path}")
        try:
            with open_npz(path, "a Motion NPZ") as data:
                keys = set(data.files)
                missing = {"joints"} - keys if fps is not None else {"joints", "fps"} - keys
                if missing:
                    raise MotionError(
                        f"{path}: missing key(s) {sorted(missing)}; a Motion NPZ has "
                        "'joints' (T, 22, 3), 'fps', 'text' and 'meta'"
                        + ("; pass fps=RATE for a file that stores no frame rate"
                           if missing == {"fps"} else "")
                    )
                joints = data["joints"]
                fps = data["fps"].item() if "fps" in keys else fps
                text = str(data["text"]) if "text" in keys else ""
                meta = json.loads(str(data["meta"])) if "meta" in keys else {}
        except NumpyFileError as err:
            raise MotionError(str(err)) from None
        except (OSError, ValueError, EOFError) as err:
            if isinstance(err, MotionError):
                raise
            raise MotionError(f"{path}: not a readable Motion NPZ ({err})") from None
        try:
            return cls(joints=joints, fps=fps, text=text, meta=meta)
        except MotionError as err:
            raise MotionError(f"{path}: {err}") from None
