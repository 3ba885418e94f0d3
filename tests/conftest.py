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
    from onearm.cli import main

    def run(*argv, capsys=None):
        return main(list(argv))

    return run
