"""Atomic file output for every writer of the project.

Data goes to a temporary file beside the target (`.<name>.<random>.part`), which replaces the
target by `os.replace` only when the write completed: a crash, an error or Ctrl-C never leaves a
half-written file under the final name, and an existing file there stays as it was. The target's
folder is created when missing; a folder that cannot be written, or a "folder" that is a file,
raises `OutputError` naming it before anything is written.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO


class OutputError(PermissionError):
    """An output location that cannot be written: read-only, or a path through a file."""


def writable_dir(folder: str | os.PathLike) -> Path:
    """Create `folder` (and its parents) if needed and check that files can be written in it;
    returns it. `OutputError` says which part of the path is in the way."""
    folder = Path(folder)
    for part in (folder, *folder.parents):
        if part.exists():
            if not part.is_dir():
                raise OutputError(f"cannot write into {folder}: {part} is a file, not a folder")
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputError(f"cannot create the output folder {folder}: "
                          f"{err.strerror or err}") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write to folder {folder} (read-only or no permission)")
    return folder


def check_output(path: str | os.PathLike, key: str = "out",
                 suffixes: tuple[str, ...] | None = None) -> Path:
    """Check, before any work and without creating anything, that the file `path` can be
    written: its suffix (any case) is one of `suffixes` (when given), it is not a folder, and
    its nearest existing folder takes a new file (a real create and delete, which also catches
    read-only mounts, where root may write anywhere else). Returns `path`; `OutputError` (or a
    ValueError for a wrong suffix) says what is wrong in terms of `key=`."""
    path = Path(path)
    if suffixes is not None and path.suffix.lower() not in suffixes:
        got = f"{path.suffix!r}" if path.suffix else "no suffix"
        raise ValueError(f"{key}={path}: expected a file name ending in "
                         f"{' or '.join(suffixes)} (got {got})")
    if path.is_dir():
        raise OutputError(f"{key}={path} is a folder; expected a file name")
    _probe(path.parent, f"cannot write {key}={path}")
    return path


def _probe(folder: Path, what: str) -> None:
    """Raise OutputError (`what`: ...) unless a file can be created in `folder`, or in its
    nearest existing ancestor when it does not exist yet; creates nothing."""
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise OutputError(f"{what}: {folder} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".probe-", suffix=".part", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise OutputError(f"{what}: folder {folder} is not writable "
                          f"({err.strerror or err})") from None


def check_folder(folder: str | os.PathLike, key: str = "out") -> Path:
    """`check_output` for an output folder: it is a folder or can become one (no file in the
    way) and files can be created where it is or will be; creates nothing."""
    folder = Path(folder)
    _probe(folder, f"cannot write into {key}={folder}")
    return folder


@contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on normal exit it replaces `path`, on any exception
    (KeyboardInterrupt included) it is removed."""
    path = Path(path)
    writable_dir(path.parent)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    # mkstemp creates 0600; give the file the permissions a plain open() would have
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp_path, 0o666 & ~umask)
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    finally:
        tmp_path.unlink(missing_ok=True)


@contextmanager
def atomic_open(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """A binary file handle whose contents appear at `path` when the block ends without error."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        yield fh


def write_atomic(path: str | os.PathLike, data: bytes | str) -> Path:
    """Write `data` (str as UTF-8) to `path` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return Path(path)
