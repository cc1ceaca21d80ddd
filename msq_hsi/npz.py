"""Reading NumPy files a user hands the tools (`.npz` archives, `.npy` arrays), never unpickling,
with errors that say what the file is instead of NumPy's guesses: an empty file, a text file
named `.npz` ("not an NPZ (zip) file", where NumPy would say it holds pickled data), a truncated
archive. Every error is a `NumpyFileError` (a ValueError) naming the file."""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

NPY_MAGIC = b"\x93NUMPY"


class NumpyFileError(ValueError):
    """A file that is not the NumPy file it is named as (or is damaged)."""


def _check(path: Path, what: str) -> None:
    if not path.is_file():
        raise FileNotFoundError(f"file not found: {path} (expected {what})")
    if path.stat().st_size == 0:
        raise NumpyFileError(f"{path}: the file is empty (0 bytes); expected {what}")


def open_npz(path: str | os.PathLike, what: str = "an NPZ archive") -> np.lib.npyio.NpzFile:
    """`np.load(path, allow_pickle=False)` of an `.npz` (use it in a `with` block), after
    checking that the file is a zip archive at all."""
    path = Path(path)
    _check(path, what)
    if not zipfile.is_zipfile(path):
        raise NumpyFileError(f"{path}: not an NPZ (zip) file; expected {what}")
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, EOFError, ValueError, zipfile.BadZipFile) as err:
        raise NumpyFileError(f"{path}: damaged NPZ file ({err}); expected {what}") from None


def load_npy(path: str | os.PathLike, what: str = "a .npy array") -> np.ndarray:
    """The array of a `.npy` file (no pickles), after checking that it is one."""
    path = Path(path)
    _check(path, what)
    with path.open("rb") as fh:
        magic = fh.read(len(NPY_MAGIC))
    if magic != NPY_MAGIC:
        kind = "an NPZ (zip) archive" if zipfile.is_zipfile(path) else "not a NumPy file"
        raise NumpyFileError(f"{path}: not a .npy array file ({kind}); expected {what}")
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, EOFError, ValueError) as err:
        raise NumpyFileError(f"{path}: damaged .npy file ({err}); expected {what}") from None
