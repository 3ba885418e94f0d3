import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("MPLBACKEND", "Agg")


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


def pytest_collection_modifyitems(config, items):
    if _on_a_pi():
        return
    skip = pytest.mark.skip(reason="needs a Raspberry Pi with the robot attached")
    for item in items:
        if "pi" in item.keywords:
            item.add_marker(skip)
