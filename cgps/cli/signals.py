"""Graceful stops: SIGINT, SIGTERM and SIGHUP ask a run to stop at its next clean point.

A long command runs its loop inside ``GracefulStop()`` and asks
``stop.requested`` between evaluations; when a signal came, it saves its
checkpoint there (a state between two evaluations, so resuming is exact)
and raises ``stop.stopped()``: main turns that into the usual exit code,
128 + the signal's number (130 for Ctrl-C, 143 for SIGTERM, 129 for
SIGHUP).  A second signal while the first is being honoured stops at once
(``Stopped`` raised from the handler, ``hard``: nothing more is saved).
"""

from __future__ import annotations

import signal
import threading

#: The signals that stop a run gracefully (SIGHUP where the platform has it).
SIGNALS = tuple(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGHUP"))
                if s is not None)


class Stopped(Exception):
    """A run stopped by a signal; ``exit_code`` is 128 + its number."""

    def __init__(self, signum: int, hard: bool = False):
        self.signum = signum
        self.name = signal.Signals(signum).name
        self.exit_code = 128 + signum
        self.hard = hard
        super().__init__(self.name)


class GracefulStop:
    """Context manager: while inside, the SIGNALS set ``requested`` instead of killing."""

    def __init__(self):
        self.signum: int | None = None
        self._old: dict[int, object] = {}

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def stopped(self) -> Stopped:
        return Stopped(self.signum if self.signum is not None else signal.SIGINT)

    def _handle(self, signum, frame):
        if self.signum is not None:  # the second one: stop now
            raise Stopped(signum, hard=True)
        self.signum = signum

    def __enter__(self) -> "GracefulStop":
        if threading.current_thread() is threading.main_thread():
            for s in SIGNALS:
                self._old[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)
        self._old.clear()
