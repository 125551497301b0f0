"""Cancelling a long operation from outside (issue 13: "cancel everywhere").

SIGINT (Ctrl-C) and SIGTERM set a flag that the operation checks at its safe points (between
files, between steps), where it stops and removes what it was making.  A ``KeyboardInterrupt``
raised wherever Python happens to be would not do: inside Blender's own Python callbacks (the
Cycles engine, handlers) Blender prints it and carries on.  Esc in the UI sets the same flag
(:meth:`Interrupts.request`).
"""

import signal
import threading

__all__ = ["Cancelled", "Interrupts"]


class Cancelled(Exception):
    """The user cancelled the operation (Esc, Ctrl-C, SIGTERM)."""


class Interrupts:
    """``with Interrupts() as stop:`` SIGINT and SIGTERM set ``stop.requested`` (the signal's name)
    instead of ending the process; ``stop.check()`` raises :class:`Cancelled` once one arrived.

    Handlers are installed only in the main thread and only over handlers Python can put back
    (the default ones or Python functions): a signal the process ignores stays ignored, and a
    handler of Blender's own (the Blender program's Ctrl-C) is left alone.  Nested uses pass a
    signal on to the outer one."""

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self):
        self.requested = None
        self._old = {}

    def request(self, reason="cancelled"):
        self.requested = self.requested or reason

    def check(self):
        if self.requested:
            raise Cancelled(self.requested)

    def _handler(self, signum, frame):
        self.request(signal.Signals(signum).name)
        outer = self._old.get(signum)
        if getattr(outer, "__self__", None).__class__ is Interrupts:
            outer(signum, frame)

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        for name in self.SIGNALS:
            sig = getattr(signal, name, None)
            if sig is None:
                continue
            current = signal.getsignal(sig)
            if current is signal.SIG_DFL or callable(current):
                self._old[sig] = current
                signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old = {}
        return False
