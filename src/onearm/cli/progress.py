"""The progress line of long commands (``train``, ``sweep``): one line on stderr,
rewritten in place, silent when stderr is not a terminal or with ``--quiet``."""

from __future__ import annotations

import sys
import time


class ProgressLine:
    """Rewrites one line of ``stream`` (stderr) at most every ``interval_s`` seconds.

    Args:
        enabled: write anything at all (the commands pass ``isatty() and not --quiet``).
        interval_s: least time between two updates, s; a forced update always shows.
    """

    def __init__(self, enabled: bool, interval_s: float = 0.1, stream=None):
        self.enabled = enabled
        self.interval_s = interval_s
        self.stream = stream or sys.stderr
        self.last = 0.0

    def show(self, text: str, force: bool = False) -> None:
        """Replace the line with ``text`` (unless the last update is too recent)."""
        now = time.monotonic()
        if not self.enabled or (now - self.last < self.interval_s and not force):
            return
        self.last = now
        self.stream.write("\r" + text)
        self.stream.flush()

    def end(self) -> None:
        """Finish the line (a newline), so what follows starts on its own line."""
        if self.enabled:
            self.stream.write("\n")


def bar(done: int, total: int, width: int = 30) -> str:
    """``[#####.....]``: ``done`` of ``total`` as a bar of ``width`` characters."""
    k = int(width * done / total) if total else width
    return f"[{'#' * k}{'.' * (width - k)}]"
