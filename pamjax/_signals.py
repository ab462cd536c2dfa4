"""Stop requests: the signals that stop a command or a rig run, and the two ways they are taken.

`SIGNAL_NAMES` names SIGINT ("Ctrl-C"), SIGTERM and SIGHUP (where the platform has it), the
signals every entry point stops on. `Interrupted` (a KeyboardInterrupt, str() the signal's
name) is what a stopped command or run raises, so that what catches KeyboardInterrupt keeps its
data and the command ends with exit 1 and one line:

- `interrupts()`: within it the first signal raises `Interrupted` where the program is (a
  `pamjax` subcommand: its work is pure computation, stopping anywhere is safe);
- `Signals`: every signal is recorded and none raises; a rig run polls `first()` between two
  samples and stops there, so the valve is vented and the files are written whatever arrives.
"""

from __future__ import annotations

import contextlib
import signal
import threading

SIGNAL_NAMES = {
    getattr(signal, name): label
    for name, label in (("SIGINT", "Ctrl-C"), ("SIGTERM", "SIGTERM"), ("SIGHUP", "SIGHUP"))
    if hasattr(signal, name)
}


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, SIGTERM or SIGHUP stopped a command or a run; str() names the signal."""


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def interrupts():
    """Within: the first SIGINT, SIGTERM or SIGHUP raises `Interrupted`; every later one is
    ignored, so that cleanup finishes. The previous handlers come back on exit. Outside the main
    thread (no handlers possible) it does nothing."""
    if not _main_thread():
        yield
        return
    seen: list[int] = []

    def handler(signum, _frame):
        seen.append(signum)
        if len(seen) == 1:
            raise Interrupted(SIGNAL_NAMES[signum])

    previous = {signum: signal.signal(signum, handler) for signum in SIGNAL_NAMES}
    try:
        yield
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


class Signals:
    """SIGINT, SIGTERM and SIGHUP as requests to stop the run, never as exceptions.

    The first one stops the runner where it next reads frames (between two samples); every one is
    recorded in `received` and none is acted on again, so the VENT and the files always finish and
    the message can name what arrived. Outside the main thread (no handlers possible) Ctrl-C
    stays a KeyboardInterrupt.
    """

    def __init__(self):
        self.received: list[str] = []
        self._old: dict = {}

    def first(self) -> str | None:
        return self.received[0] if self.received else None

    def _handle(self, signum, _frame) -> None:
        self.received.append(SIGNAL_NAMES.get(signum, f"signal {signum}"))

    def __enter__(self) -> Signals:
        if _main_thread():
            for signum in SIGNAL_NAMES:
                self._old[signum] = signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for signum, old in self._old.items():
            signal.signal(signum, old)
