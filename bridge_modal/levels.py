"""The one vocabulary of status levels: ``diagnostic_msgs/DiagnosticStatus``'s.

A :class:`Level` is an ``int`` (the byte a DiagnosticStatus carries) with a name ("OK",
"WARN", "ERROR", "STALE" — the words the monitor's CSVs, history and reports use):
``Level["WARN"] == 1``, ``Level(2).name == "ERROR"``, and ``max`` of two levels is the worse.
"""

from enum import IntEnum


class Level(IntEnum):
    """A status level (``diagnostic_msgs/DiagnosticStatus.level``)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


#: Level name → its byte value (the mapping form of :class:`Level`, for tables and lookups).
LEVELS = {lv.name: int(lv) for lv in Level}
