"""Status levels shared by the monitor's statuses: ``diagnostic_msgs/DiagnosticStatus``'s."""

#: Level name → the byte value of DiagnosticStatus.level.
LEVELS = {"OK": 0, "WARN": 1, "ERROR": 2, "STALE": 3}
