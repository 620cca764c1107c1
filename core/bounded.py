"""Work whose cost its input does not bound, run in a forked child with a time and a memory limit.

``run_bounded(function, *args, seconds=..., megabytes=...)`` forks. The child limits its address
space to what it shares with the parent plus ``megabytes`` MiB (RLIMIT_AS, read from
/proc/self/statm; where that is missing, only the time is limited) and its CPU time to a little
over ``seconds`` (RLIMIT_CPU, so that a child whose parent is killed still ends), calls
``function(*args)`` and sends the result, or the exception it raised, pickled through a pipe. The
parent waits at most ``seconds`` of wall time, then kills the child. Running out of either limit
is a ``LimitExceeded`` naming it (``limit`` is "time" or "memory"); a child that dies without an
answer (a signal) is one too ("crash"). An exception of the function is raised again in the
parent. An interrupt of the parent kills the child first.

Forking copies the parent, so the function and its arguments need not pickle (only the answer
does) and no interpreter is started: the cost is a few milliseconds. POSIX only, as the process
pool of the studies.
"""
from __future__ import annotations

import math
import os
import pickle
import resource
import select
import signal
import time
from collections.abc import Callable
from typing import Any


class LimitExceeded(RuntimeError):
    """The bounded work ran out of time or memory, or its process died (``limit`` says which)."""

    def __init__(self, limit: str, detail: str):
        super().__init__(detail)
        self.limit = limit

    def __reduce__(self):
        return type(self), (self.limit, str(self))


def _address_space() -> int | None:
    """The bytes of address space this process maps now (Linux), else None."""
    try:
        with open("/proc/self/statm", "rb") as fh:
            return int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return None


MAX_CPU_SECONDS = 1e9
MAX_MEGABYTES = 1e12
"""Limits at or beyond these are no limit (the kernel counts CPU time in nanoseconds in 64 bits)."""


def _lower(which: int, soft: int) -> None:
    """Set the soft resource limit ``which`` to ``soft``, within the hard limit."""
    hard = resource.getrlimit(which)[1]
    resource.setrlimit(which, (soft if hard == resource.RLIM_INFINITY else min(soft, hard), hard))


def _child(write_fd: int, function: Callable, args: tuple, seconds: float, megabytes: float) -> None:
    """The forked child: limits, the call, the pickled answer; never returns (``os._exit``)."""
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):  # not the parent's handlers; an ignored signal stays ignored
            if signal.getsignal(sig) is not signal.SIG_IGN:
                signal.signal(sig, signal.SIG_DFL)
        _lower(resource.RLIMIT_CORE, 0)  # SIGXCPU would dump core
        if seconds < MAX_CPU_SECONDS:
            _lower(resource.RLIMIT_CPU, math.ceil(seconds) + 1)
        mapped = _address_space()
        if mapped is not None and megabytes < MAX_MEGABYTES:
            _lower(resource.RLIMIT_AS, mapped + int(megabytes * 1024 * 1024))
        try:
            answer = (True, function(*args))
        except MemoryError:
            answer = (False, LimitExceeded("memory", f"used more than {megabytes:g} MiB"))
        except BaseException as err:  # noqa: BLE001 - every exception goes back to the parent
            answer = (False, err)
        try:
            data = pickle.dumps(answer)
        except Exception as err:  # noqa: BLE001 - an answer that does not pickle
            data = pickle.dumps((False, RuntimeError(f"{type(answer[1]).__name__}: {answer[1]} ({err})")))
        with os.fdopen(write_fd, "wb") as fh:
            fh.write(data)
    finally:
        os._exit(0)


def _read_all(fd: int, deadline: float) -> bytes | None:
    """Everything the child writes until it closes the pipe, or None when the deadline passes."""
    chunks = []
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        if not select.select([fd], [], [], min(left, 3600.0))[0]:  # select refuses huge timeouts
            continue
        chunk = os.read(fd, 1 << 20)
        if not chunk:
            return b"".join(chunks)
        chunks.append(chunk)


def run_bounded(function: Callable[..., Any], *args: Any, seconds: float, megabytes: float) -> Any:
    """``function(*args)`` computed in a forked child with at most ``seconds`` of wall time and
    ``megabytes`` MiB of memory beyond the parent's (module doc); raises ``LimitExceeded``."""
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(read_fd)
        _child(write_fd, function, args, seconds, megabytes)
    os.close(write_fd)
    data = status = None
    try:
        data = _read_all(read_fd, time.monotonic() + seconds)
    finally:
        os.close(read_fd)
        if data is None:  # out of time, or the parent interrupted: the child may still run
            _kill(pid)
        try:
            status = os.waitpid(pid, 0)[1]
        except ChildProcessError:  # SIGCHLD ignored: the child was reaped already
            pass
    if data is None:
        raise LimitExceeded("time", f"took longer than {seconds:g} s")
    if not data:
        died = os.WTERMSIG(status) if status is not None and os.WIFSIGNALED(status) else None
        if died in (signal.SIGKILL, signal.SIGSEGV):  # the kernel's answer to memory exhaustion
            raise LimitExceeded("memory", f"was killed by signal {died} (out of memory?) with a limit of "
                                          f"{megabytes:g} MiB")
        if died == signal.SIGXCPU:
            raise LimitExceeded("time", f"used more than {math.ceil(seconds) + 1} s of CPU time")
        raise LimitExceeded("crash", f"ended without an answer (status {status})")
    ok, value = pickle.loads(data)
    if ok:
        return value
    raise value


def _kill(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
