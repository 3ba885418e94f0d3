"""onearm.stopping: Ctrl-C and SIGTERM held off while records are written, and never lost."""

import os
import signal

import pytest

from onearm import stopping
from onearm.stopping import Terminated, signals_deferred, sigterm_raises

SIGS = (signal.SIGINT, signal.SIGTERM)


def _handlers():
    return {s: signal.getsignal(s) for s in SIGS}


def test_a_ctrl_c_inside_the_block_is_raised_after_it():
    before = _handlers()
    done = []
    with pytest.raises(KeyboardInterrupt):
        with signals_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            done.append("written")
    assert done == ["written"]
    assert _handlers() == before


def test_a_sigterm_inside_the_block_is_raised_after_it_as_terminated():
    before = _handlers()
    with pytest.raises(Terminated):
        with sigterm_raises(), signals_deferred():
            os.kill(os.getpid(), signal.SIGTERM)
    assert _handlers() == before


def _pending_at(call: int, monkeypatch):
    """signal.signal raising KeyboardInterrupt on its ``call``-th use, before installing,
    as CPython's does when a Ctrl-C is pending (it runs pending handlers first)."""
    real = signal.signal
    calls = []

    def fake(signum, handler):
        calls.append(signum)
        if len(calls) == call:
            raise KeyboardInterrupt("pending Ctrl-C")
        return real(signum, handler)

    monkeypatch.setattr(stopping.signal, "signal", fake)
    return calls


@pytest.mark.parametrize("call, body_ran", [(1, False), (2, False), (3, True), (4, True)])
def test_a_ctrl_c_while_the_handlers_are_swapped_leaves_none_stale(call, body_ran,
                                                                   monkeypatch):
    """Calls 1-2 swap the noting handlers in (the Ctrl-C stops the run before the block),
    3-4 put the originals back (it stops the run after the block)."""
    before = _handlers()
    _pending_at(call, monkeypatch)
    ran = []
    with pytest.raises(KeyboardInterrupt):
        with signals_deferred():
            ran.append("body")
    monkeypatch.undo()
    assert ran == (["body"] if body_ran else [])
    assert _handlers() == before  # no noting handler left behind
    with pytest.raises(KeyboardInterrupt):  # and the next Ctrl-C still stops
        os.kill(os.getpid(), signal.SIGINT)
