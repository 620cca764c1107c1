"""One way to write a file: whole or not at all.

``atomic_write(path, write)`` calls ``write(fh)`` on a temporary file beside ``path`` (binary
mode), flushes and fsyncs it, gives it the permissions a new file gets from the umask
(0666 & ~umask, as any Unix tool creates files), and renames it onto ``path`` with ``os.replace``.
A reader therefore sees the old file or the new one, never a part; an interrupted write leaves
the old file and no temporary behind. The directory is fsynced after the rename where the
platform allows, so the rename survives a crash.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, write: Callable[[BinaryIO], object]) -> None:
    """write(fh) into a temp file beside ``path``, then replace ``path`` with it (module doc)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:  # make the rename durable; not possible on every platform
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass
