"""One way to write a file: whole or not at all, and only onto a regular file or a new one.

``atomic_write(path, write)`` calls ``write(fh)`` on a temporary file beside ``path`` (binary
mode), flushes and fsyncs it, gives it the permissions a new file gets from the umask
(0666 & ~umask, as any Unix tool creates files), and renames it onto ``path`` with ``os.replace``.
A reader therefore sees the old file or the new one, never a part; an interrupted write leaves
the old file and no temporary behind. The directory is fsynced after the rename where the
platform allows, so the rename survives a crash.

Renaming onto a path replaces whatever is there, so every output first passes
``check_output_target``: the target is a regular file or absent, in an existing writable folder.
A symbolic link is refused (the rename would replace the link, not write its file), and so are a
directory, a device such as /dev/null, a FIFO and a socket. ``check_outputs`` checks a command's
outputs together: none of them may be one of its inputs or another of its outputs (compared as
resolved paths, and as the same file through links where both exist). Any refusal or failed
write is an ``OutputError``, one line naming the path.
"""
from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable, Mapping

_KINDS = ((stat.S_ISDIR, "a directory, not a file"), (stat.S_ISCHR, "a character device"),
          (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))


class OutputError(OSError):
    """An output path that must not or cannot be written (one line, naming the path)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _named(path: Path, flag: str | None) -> str:
    return f"{flag}: {path}" if flag else str(path)


def check_output_target(path: str | Path, flag: str | None = None) -> Path:
    """``path`` if a file may be written there (module doc), else an OutputError; ``flag`` (the
    option that named it) starts the message."""
    path = Path(path)
    if str(path) == "-":
        raise OutputError(f"{_named(path, flag)}: '-' is not stdout here; give a file name")
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as err:
        raise OutputError(f"{_named(path, flag)}: cannot write: {err.strerror or err}") from None
    if mode is not None and stat.S_ISLNK(mode):
        raise OutputError(f"{_named(path, flag)} is a symbolic link (to {os.readlink(path)}): outputs are not "
                          "written through links; give the file's own path")
    for test, kind in _KINDS:
        if mode is not None and test(mode):
            raise OutputError(f"{_named(path, flag)} is {kind}: an output must be a regular file or a new one")
    parent = path.parent
    if not parent.is_dir():
        raise OutputError(f"{_named(path, flag)}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or (mode is not None and not os.access(path, os.W_OK)):
        raise OutputError(f"{_named(path, flag)} is not writable")
    return path


def _same(a: Path, b: Path) -> bool:
    """Whether a and b name one file: the same inode where both exist, else the same resolved path."""
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def check_outputs(outputs: Mapping[str, str | Path | None], inputs: Mapping[str, str | Path | None] = {}) -> None:
    """Check every given output (``check_output_target``, keyed by flag) and that none of them is
    an input of the same command or another output; None entries are not given."""
    outs = [(flag, Path(p)) for flag, p in outputs.items() if p is not None]
    ins = [(flag, Path(p)) for flag, p in inputs.items() if p is not None]
    for i, (flag, path) in enumerate(outs):
        check_output_target(path, flag)
        for other, source in ins:
            if _same(path, source):
                raise OutputError(f"{flag}: {path} is also the input {other}: it would be overwritten")
        for other, target in outs[:i]:
            if _same(path, target):
                raise OutputError(f"{flag}: {path} is also the output {other}: give each output its own file")


def atomic_write(path: str | Path, write: Callable[[BinaryIO], object]) -> None:
    """write(fh) into a temp file beside ``path``, then replace ``path`` with it (module doc); an
    unwritable target or a failed write is an OutputError."""
    path = check_output_target(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as err:
        raise OutputError(f"{path}: cannot write: {err.strerror or err}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except OSError as err:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OutputError):
            raise
        raise OutputError(f"{path}: cannot write: {err.strerror or err}") from None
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
