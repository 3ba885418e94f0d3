"""Shared helpers and markers.

``@pytest.mark.needs("mujoco", "sim")``: the test needs the optional module; where it is
not installed (the Pi's ``onearm[pi,test]``) the test is skipped with the extra that
brings it. A whole file: ``pytestmark = pytest.mark.needs(...)``. Looked up without
importing the module, so collection stays cheap and the Pi install never loads MuJoCo.
"""

import importlib.util
import os
import signal
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("MPLBACKEND", "Agg")
# Ctrl-C as in a terminal, for the tests of stopping (in this process and in the runs it
# starts, which inherit an ignored SIGINT): a suite started in the background (nohup, a
# shell's `&`) inherits SIGINT ignored, and then no Ctrl-C would ever arrive
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def onearm_cmd() -> list[str]:
    """The installed CLI, run as a real process."""
    return [sys.executable, "-m", "onearm"]


@pytest.fixture
def run_cli():
    """Run ``onearm`` in-process through main(argv); returns (code, stdout, stderr)."""
    from onearm.cli.main import main

    def run(*argv, capsys=None):
        return main(list(argv))

    return run


def _on_a_pi() -> bool:
    try:
        return "Raspberry Pi" in Path("/proc/device-tree/model").read_text(errors="ignore")
    except OSError:
        return False


def installed(module: str) -> bool:
    """Whether the optional ``module`` can be imported (without importing it)."""
    return importlib.util.find_spec(module) is not None


def pytest_collection_modifyitems(config, items):
    on_pi = _on_a_pi()
    skip_pi = pytest.mark.skip(reason="needs a Raspberry Pi with the robot attached")
    for item in items:
        if item.get_closest_marker("pi") is not None and not on_pi:  # not the folder tests/robots/pi
            item.add_marker(skip_pi)
        for m in item.iter_markers("needs"):
            module, extra = m.args
            if not installed(module):
                item.add_marker(pytest.mark.skip(
                    reason=f"needs {module}: pip install 'onearm[{extra}]'"))


@pytest.fixture(scope="session")
def sim_crawl_run(tmp_path_factory) -> Path:
    """The default crawl run on the simulated robot (``onearm train --task crawl``), trained
    once for every test that reads it. Read it only: a test that writes into a run (a
    report, a resume) copies it first (``shutil.copytree``)."""
    if not installed("mujoco"):
        pytest.skip("needs mujoco: pip install 'onearm[sim]'")
    from onearm.cli.main import main

    d = tmp_path_factory.mktemp("sim-crawl") / "r"
    assert main(["train", "--task", "crawl", "--quiet", "--out", str(d)]) == 0
    return d
