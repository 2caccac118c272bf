"""Atomic file writes and validated ``.npz`` reads shared by every file format of the project.

Writers go through a temporary file in the target folder, ``fsync`` and an atomic rename, so
a crash never leaves a half-written file behind; readers refuse what is not an ``.npz``
archive with a ``ValueError`` naming the file.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import zipfile
from pathlib import Path

import numpy as np


def open_npz(path) -> np.lib.npyio.NpzFile:
    """Open an ``.npz`` archive (arrays only, no pickles) or raise ``ValueError`` naming it."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"file {str(p)!r} does not exist or is not a regular file")
    with open(p, "rb") as fh:
        head = fh.read(6)
    if not head.startswith((b"PK\x03\x04", b"\x93NUMPY")):  # zip (.npz) or .npy
        raise ValueError(f"file {str(p)!r} is not an .npz file (a zip archive of arrays)")
    try:
        data = np.load(p, allow_pickle=False)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ValueError(f"file {str(p)!r} is not a readable .npz file: {exc}") from exc
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise ValueError(f"file {str(p)!r} holds a single .npy array, not an .npz archive")
    return data


def read_key(data, key: str, path) -> np.ndarray:
    """``data[key]`` of an open archive, or ``ValueError`` naming the missing or bad key."""
    if key not in data.files:
        raise ValueError(f"file {str(path)!r} lacks the required key {key!r}")
    try:
        return data[key]
    except ValueError as exc:  # object arrays are refused with allow_pickle=False
        raise ValueError(f"key {key!r} of {str(path)!r} cannot be read: {exc}") from exc


def new_file_mode() -> int:
    """The mode ``open()`` gives a new file under the current umask."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


@contextlib.contextmanager
def atomic_open(path, mode: int | None = None):
    """A binary file that becomes ``path`` only once the block completes without error.

    The bytes go to a temporary file beside ``path``, are flushed to disk and renamed onto
    it; on an error the temporary file is removed and ``path`` is left as it was. ``mode``
    (default: what ``open()`` gives under the umask) is set before the first byte lands,
    so a private key is never readable by others, not even half-written.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        os.fchmod(fd, new_file_mode() if mode is None else mode)
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_savez(path, arrays: dict[str, np.ndarray], compressed: bool = False) -> Path:
    """Write ``arrays`` to ``path`` atomically (:func:`atomic_open`)."""
    with atomic_open(path) as f:
        (np.savez_compressed if compressed else np.savez)(f, **arrays)
    return Path(path)


def atomic_write_bytes(path, data: bytes, mode: int | None = None) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_open`), with ``mode``."""
    with atomic_open(path, mode) as f:
        f.write(data)
    return Path(path)


def atomic_write_text(path, text: str, mode: int | None = None) -> Path:
    """:func:`atomic_write_bytes` of ``text`` encoded as UTF-8."""
    return atomic_write_bytes(path, text.encode("utf-8"), mode)
