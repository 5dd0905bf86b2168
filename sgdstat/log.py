"""Where sgdstat's messages go: module loggers in the library, handlers in the applications.

Library code logs to its module's logger, ``logging.getLogger(__name__)``
(``sgdstat.pipeline``, ``sgdstat.data.synth``, ...), progress lines of long steps at INFO, and
attaches no handler: a program that uses the library routes or silences them like any
logger's (``logging.getLogger("sgdstat").setLevel(logging.WARNING)``); Python's default
shows nothing below WARNING. Warnings a caller can act on stay ``warnings.warn``.

The applications call :func:`configure`: the workflow scripts through
:func:`sgdstat.workflow_config.log_to_file` (the rule's log file, :data:`WORKFLOW_FORMAT`)
and the command line in :func:`sgdstat.cli.main` (stderr, ``sgdstat COMMAND: message``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable

__all__ = ["WORKFLOW_FORMAT", "configure"]

WORKFLOW_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"
"""Format of the records in a workflow rule's log file."""


def configure(stream, fmt: str = WORKFLOW_FORMAT, *,
              level: int = logging.INFO) -> Callable[[], None]:
    """Send the records of the ``sgdstat`` loggers at ``level`` and above to ``stream``.

    For applications, not library code.

    Parameters
    ----------
    stream : file-like
        Text stream the records are written to (flushed after each).
    fmt : str, optional
        :class:`logging.Formatter` format (default :data:`WORKFLOW_FORMAT`).
    level : int, optional
        Lowest level passed on (default INFO: progress lines included).

    Returns
    -------
    callable
        ``undo()`` removes the handler and restores the logger's level (the command line
        calls it when a command ends, so commands run in one process stay separate).
    """
    logger = logging.getLogger("sgdstat")
    handler = logging.StreamHandler(stream)
    handler.setFormatter(logging.Formatter(fmt))
    previous = logger.level
    logger.addHandler(handler)
    logger.setLevel(level)

    def undo() -> None:
        logger.removeHandler(handler)
        logger.setLevel(previous)

    return undo
