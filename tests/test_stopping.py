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


@pytest.mark.parametrize("call", [1, 2])
def test_a_ctrl_c_while_the_handlers_are_swapped_in_stops_before_the_block(call,
                                                                            monkeypatch):
    before = _handlers()
    _pending_at(call, monkeypatch)
    ran = []
    with pytest.raises(KeyboardInterrupt):
        with signals_deferred():
            ran.append("body")
    monkeypatch.undo()
    assert ran == []
    assert _handlers() == before  # no noting handler left behind


@pytest.mark.parametrize("call", [3, 4])
def test_a_ctrl_c_while_the_handlers_are_restored_leaves_none_stale(call, monkeypatch):
    before = _handlers()
    _pending_at(call, monkeypatch)
    ran = []
    with pytest.raises(KeyboardInterrupt):
        with signals_deferred():
            ran.append("body")
    monkeypatch.undo()
    assert ran == ["body"]
    assert _handlers() == before
    with pytest.raises(KeyboardInterrupt):  # and the next Ctrl-C still stops
        os.kill(os.getpid(), signal.SIGINT)
