"""Log lines for the events a node reports, without rclpy's per-call caller lookup.

Why: ``RcutilsLogger.info`` finds its caller with ``inspect.getframeinfo`` on every call,
which reads and stats source files: 0.6 ms a line on this machine, and tens of ms for a
process' first line (``inspect.getmodule`` walks every imported module). The CA-MPC node
logs each protocol event, several per exchange, so that cost fell inside the resolution
latency. :func:`log_line` passes rcutils the call site it is given instead; what reaches
the console and ``/rosout`` is the same (severity, logger name, text, function, file and
line). The severity threshold is honoured as rclpy does. Where the C entry point is missing
(another rclpy) it falls back to the logger's own method.
"""

from __future__ import annotations

from rclpy.impl.rcutils_logger import RcutilsLogger
from rclpy.logging import LoggingSeverity

try:
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    _LOG = _rclpy.rclpy_logging_rcutils_log
except (ImportError, AttributeError):  # pragma: no cover - other rclpy versions
    _LOG = None


def log_line(
    logger: RcutilsLogger,
    severity: LoggingSeverity,
    text: str,
    function: str,
    file: str,
    line: int = 0,
) -> bool:
    """Log ``text`` at ``severity`` on ``logger`` as if from ``function`` in ``file``.

    Returns whether the line passed the logger's threshold.
    """
    if not logger.is_enabled_for(severity):
        return False
    if _LOG is None:  # pragma: no cover
        return bool(logger.log(text, severity))
    _LOG(LoggingSeverity(severity), logger.name, text, function, file, int(line))
    return True
