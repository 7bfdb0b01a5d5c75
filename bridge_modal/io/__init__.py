"""Formats and validators: the floor below the monitor, the twin and the identification.

What the layers above import to read and check their inputs — plausibility limits
(``plausible``), scenario and vehicle-class files (``scenario``), file lookup (``paths``), the
MCAP reader and writer (``bag``, ``recording``), message schemas (``schemas``), the
identified-modes format (``identified``), accelerations from files (``accelerations``) and the
SQLite window history (``history``). Modules here import only the core, the error type, the
level vocabulary and each other (a test enforces it); readers and writers of the upper
layers' objects live in :mod:`bridge_modal.workflows`.
"""
