"""Stopping on Ctrl-C and SIGTERM, written once.

A run stops on Ctrl-C (SIGINT, Python's ``KeyboardInterrupt``) and on SIGTERM (what
``kill`` and systemd send), the same way: :func:`sigterm_raises` turns SIGTERM into
:class:`Terminated`, a ``KeyboardInterrupt``, so one ``except KeyboardInterrupt`` (the
CLI's exit code 130, the Pi robot's safe stop) handles both. :func:`signals_deferred`
holds both signals off while a generation's records are written, so a stop never leaves a
generation half-recorded. Handlers are installed on the main thread only (Python allows no
other); elsewhere both are no-ops.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Any, Iterator


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived (``kill``, ``systemctl stop``): handled like Ctrl-C."""


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def sigterm_raises(message: str = "SIGTERM") -> Iterator[None]:
    """Inside the block, SIGTERM raises :class:`Terminated` (``message``); the previous
    handler is restored on leaving."""
    if not _main_thread():
        yield
        return

    def on_term(signum, frame):
        raise Terminated(message)

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _set_handlers(handlers: dict[int, Any]) -> BaseException | None:
    """Install every handler of ``handlers``, even if a signal's handler raises meanwhile.

    ``signal.signal`` runs the handlers of signals already pending before it installs the
    new one, so a Ctrl-C that came a moment ago raises ``KeyboardInterrupt`` out of it and
    the handler is not installed: without the retry, one stale handler stays and every
    later Ctrl-C is only noted in a list nobody reads. The first such exception is returned
    for the caller to raise once every handler is in place."""
    raised: BaseException | None = None
    for signum, handler in handlers.items():
        while True:
            try:
                signal.signal(signum, handler)
                break
            except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (Terminated)
                raised = raised or exc
    return raised


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM inside the block, then act on the first one that came.

    The handlers are swapped for ones that only note the signal (a signal the C level
    caught just before is also handled by the swapped handler, since Python looks the
    handler up when it runs it); afterwards the original handlers are restored and called.
    A signal that arrives while the handlers are being swapped in or out is never lost and
    never leaves a noting handler behind (:func:`_set_handlers`): one that comes before
    the swap stops the run before the block, as it would have a moment earlier.
    """
    if not _main_thread():
        yield
        return
    caught: list[tuple[int, Any]] = []
    sigs = (signal.SIGINT, signal.SIGTERM)
    old = {s: signal.getsignal(s) for s in sigs}

    def note(signum, frame):
        caught.append((signum, frame))

    early = _set_handlers(dict.fromkeys(sigs, note))
    try:
        if early is not None:
            raise early
        yield
    finally:
        late = _set_handlers(old)
        for signum, frame in caught[:1]:
            handler = old[signum]
            if callable(handler):
                handler(signum, frame)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(signum)
        if late is not None:
            raise late
