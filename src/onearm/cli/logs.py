"""Where the running robot's reports go: the standard ``logging`` module, to stderr.

Every module logs to ``logging.getLogger(__name__)`` (under ``onearm``): I2C retries and
give-ups (:mod:`onearm.hardware.mpu6050`), faults and safe stops
(:mod:`onearm.robots.pi.robot`), resumes (:mod:`onearm.learner.loop`): retries, resumes
interruptions and safe stops at INFO, a transfer given up and a fault at WARNING.
:func:`configure` gives the ``onearm`` logger one handler writing to stderr, at the level
of ``--log-level``, else of the ``ONEARM_LOG`` environment variable, else INFO under
systemd (which sets ``JOURNAL_STREAM``) and ERROR elsewhere: quiet on a terminal, where
the command's own one-line error already says what went wrong.
Under systemd each line starts with its syslog priority (``<6>`` info, ``<4>`` warning),
which the journal reads, so ``journalctl -u onearm -p warning`` filters by level.
"""

from __future__ import annotations

import logging
import os
import sys

from onearm.errors import BadInput

LEVELS = ("debug", "info", "warning", "error")
_PRIORITY = {logging.DEBUG: 7, logging.INFO: 6, logging.WARNING: 4, logging.ERROR: 3,
             logging.CRITICAL: 2}


class _Stderr(logging.StreamHandler):
    """A handler on whatever ``sys.stderr`` is when a record is written."""

    def __init__(self, journal: bool):
        super().__init__()
        self.journal = journal

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, _):
        pass

    def format(self, record: logging.LogRecord) -> str:
        line = super().format(record)
        if self.journal:
            return f"<{_PRIORITY.get(record.levelno, 6)}>{line}"
        return line


def configure(level: str | None = None, environ=None) -> int:
    """Set up the ``onearm`` logger's stderr handler (replacing an earlier one); returns
    the level. ``level``: one of :data:`LEVELS` (``--log-level``), or None for the
    environment's choice."""
    environ = os.environ if environ is None else environ
    journal = "JOURNAL_STREAM" in environ
    name = level or environ.get("ONEARM_LOG") or ("info" if journal else "error")
    if name.lower() not in LEVELS:
        raise BadInput(f"ONEARM_LOG={name!r} is invalid: use one of {', '.join(LEVELS)}")
    value = getattr(logging, name.upper())
    logger = logging.getLogger("onearm")
    for h in [h for h in logger.handlers if isinstance(h, _Stderr)]:
        logger.removeHandler(h)
    handler = _Stderr(journal)
    handler.setFormatter(logging.Formatter("onearm %(levelname)s %(name)s: %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(value)
    return value
