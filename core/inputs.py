"""Bounded reading of the files a user points at: case, study, gates and baseline files, records.

``read_text_file(path, what)`` returns the text of a regular file of at most ``max_bytes``
(default ``MAX_INPUT_BYTES``, 16 MiB) decoded as UTF-8. A symlink is followed, and what it points
at must itself be a regular file. Everything else is an ``InputError`` with one line naming the
path and the problem: a missing path, a directory, a device, FIFO or socket (``/dev/zero`` would
be read forever, a FIFO would block), a file over the limit (read no further than the limit, so a
file that grows is bounded too), bytes that are not UTF-8, and a file that cannot be read
(permissions, a name over the OS limit, a symlink loop).

``load_toml_file`` reads such a file as TOML (``parse_toml`` parses text the same way): a syntax
error is one line, and so are tables and arrays nested deeper than ``MAX_TOML_DEPTH`` (tomllib
recurses once per level, so 5 000 ``[`` would exhaust Python's stack; no file of this project
nests more than four levels).

Callers turn an ``InputError`` into their own one-line error (``CaseFileError``, ``StudyError``,
``GateUsageError``), so each command reports it as any other bad input.
"""
from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path
from typing import Any

MAX_INPUT_BYTES = 16 * 1024 * 1024
"""The largest file read as input (bytes); a case, study or gates file is a few KB."""
MAX_TOML_DEPTH = 32
"""The deepest nesting of tables and arrays accepted in a TOML input."""


class InputError(ValueError):
    """An input file that cannot be read as text (one line naming the path)."""


_KINDS = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
          (stat.S_ISSOCK, "a socket"))


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def read_text_file(path: str | Path, what: str, max_bytes: int = MAX_INPUT_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (``what`` names it in errors, e.g. "case
    file"), at most ``max_bytes`` long; an ``InputError`` otherwise (module doc)."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode  # follows symlinks: the target is what is read
        if not stat.S_ISREG(mode):
            raise InputError(f"{path}: is {_kind(mode)}, not a {what} (a {what} must be a regular file)")
        # O_NONBLOCK: should the path become a FIFO after the check, opening it does not block
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
        with os.fdopen(fd, "rb") as fh:
            mode = os.fstat(fh.fileno()).st_mode
            if not stat.S_ISREG(mode):
                raise InputError(f"{path}: is {_kind(mode)}, not a {what} (a {what} must be a regular file)")
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise InputError(f"{path}: no such {what}") from None
    except OSError as err:
        raise InputError(f"{path}: cannot read the {what}: {err.strerror or err}") from None
    if len(data) > max_bytes:
        raise InputError(f"{path}: the {what} is larger than {max_bytes} bytes, the limit of a file read as input")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise InputError(f"{path}: not a UTF-8 text file ({err.reason} at byte {err.start})") from None


def _depth(data: Any) -> int:
    """The nesting depth of tables and arrays in parsed TOML (iterative: no recursion limit)."""
    deepest, stack = 0, [(data, 1)]
    while stack:
        value, depth = stack.pop()
        children = value.values() if isinstance(value, dict) else value if isinstance(value, list) else ()
        deepest = max(deepest, depth)
        if depth <= MAX_TOML_DEPTH:
            stack.extend((child, depth + 1) for child in children if isinstance(child, (dict, list)))
    return deepest


def parse_toml(text: str, origin: str | Path) -> dict[str, Any]:
    """TOML text as data; a syntax error or too deep a nesting is an ``InputError`` naming
    ``origin``."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{origin}: invalid TOML: {' '.join(str(err).split())}") from None
    except RecursionError:
        data = None
    if data is None or _depth(data) > MAX_TOML_DEPTH:
        raise InputError(f"{origin}: invalid TOML: tables or arrays nested more than {MAX_TOML_DEPTH} levels deep")
    return data


def load_toml_file(path: str | Path, what: str, max_bytes: int = MAX_INPUT_BYTES) -> dict[str, Any]:
    """The TOML data of the file ``path`` read by ``read_text_file`` (both checks in one line)."""
    return parse_toml(read_text_file(path, what, max_bytes), path)
