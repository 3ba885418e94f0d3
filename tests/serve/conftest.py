"""Fixtures the serve tests share: one finished run for the whole session (read only: a
test that writes copies it), a runs folder holding a copy of it, a test client and a live
server over that folder. The serve extra is imported only when a fixture is used."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from servetools import client_for, make_run


@pytest.fixture(scope="session")
def finished(tmp_path_factory) -> Path:
    """The paper's Case 1 on the kinematic robot, 12 generations (not converged)."""
    return make_run(tmp_path_factory.mktemp("src") / "done", generations=12)


@pytest.fixture
def runs(tmp_path, finished) -> Path:
    """A runs folder holding a copy of ``finished`` as ``done``."""
    root = tmp_path / "runs"
    root.mkdir()
    shutil.copytree(finished, root / "done")
    return root


@pytest.fixture
def client(runs):
    with client_for(runs) as c:
        yield c


@pytest.fixture
def live(runs):
    """A real server on 127.0.0.1 (a free port) over ``runs``."""
    from onearm.cli.serve import Server, bind

    server = Server(runs, None, bind("127.0.0.1", 0), "127.0.0.1").start()
    yield server
    server.stop()
