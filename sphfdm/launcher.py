"""The ``sphfdm`` command's entry point: interrupts first, then the command.

A SIGINT (Ctrl-C) or SIGTERM may come at any moment, also while numpy, scipy and the solvers are
still importing. ``main`` installs the handling before anything heavy is imported, in three phases:

* while the command's modules import, a signal ends the process at once: nothing is written yet,
  and an exception raised inside an import can come out as another (numpy turns it into an
  ImportError), with a traceback;
* while the command runs, the first signal raises ``Interrupted`` (a KeyboardInterrupt), which
  unwinds it (a study stops its workers; the runs already written are kept); whatever exception
  that unwinding ends in, the command ends as interrupted;
* a further signal, or one after the command has ended, ends the process at once.

Every way ends with one line, ``sphfdm: interrupted``, exit status 128 + the signal number (130
for SIGINT, 143 for SIGTERM) and no traceback. Only always-loaded standard modules are imported
here, and ``sphfdm/__init__.py`` binds its names lazily, so what precedes the handling is the
interpreter's own start.
"""
from __future__ import annotations

import os
import signal
import sys

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_received: list[int] = []
_raising = False
"""Whether a first signal raises ``Interrupted`` (while the command runs) or ends the process."""


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived while the command ran; ``args[0]`` is the signal number."""


def _on_signal(signum: int, frame) -> None:
    first = not _received
    _received.append(signum)
    if first and _raising:
        raise Interrupted(signum)
    _exit_now(say=first or _raising)


def _exit_now(say: bool) -> None:
    """Leave without unwinding further: the command has not started, is already unwinding, or has
    ended."""
    if say:
        _say("sphfdm: interrupted")
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except BaseException:  # a closed pipe, or a flush this signal interrupted
            pass
    os._exit(128 + _received[0])


def _say(line: str) -> None:
    try:
        os.write(2, (line + "\n").encode())
    except OSError:
        pass


def main(argv: list[str] | None = None) -> int:
    """Run ``sphfdm`` (``studies.cli.main``) with the interrupt handling above; its exit status."""
    global _raising
    for signum in STOP_SIGNALS:
        signal.signal(signum, _on_signal)
    from .studies.cli import main as command

    _raising = True
    try:
        code = command(argv)
    except BaseException:
        if not _received:
            raise
        _say("sphfdm: interrupted")
    finally:
        _raising = False
    return 128 + _received[0] if _received else code
