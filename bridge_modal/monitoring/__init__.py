"""Online monitoring, free of ROS: one state machine for the node and the offline replay.

* :mod:`~bridge_modal.monitoring.state` — traffic state → loaded-bridge prediction →
  comparison with measured frequencies (per layout or over an OMA window).
* :mod:`~bridge_modal.monitoring.temperature` — temperature readings and their window means.
* :mod:`~bridge_modal.monitoring.baseline` — what healthy looks like: the traffic-compensated
  frequencies as a function of temperature (or of hidden environmental factors), learnt from a
  training period, with the residual covariance.
* :mod:`~bridge_modal.monitoring.alarms` — novelty index (Hotelling T²) and per-mode limits at a
  stated false-alarm rate, with k-of-n persistence.
* :mod:`~bridge_modal.monitoring.health` — training and assessment, window by window.

Everything takes time as an argument (s): a replay gives the answers of the live run.
"""

from bridge_modal.levels import LEVELS, Level
from bridge_modal.monitoring.state import (DEFAULTS, MAX_HISTORY, MAX_VEHICLES,
                                           MAX_WINDOW_S, MeasurementState, ModeStatus,
                                           MonitorSettings, Prediction, PredictionHistory,
                                           Predictor, SolveSchedule, TrafficState,
                                           WindowedMeasurements, WindowStats, compare,
                                           diagnostics_report, parse_parameters,
                                           validate_measured)

__all__ = ["DEFAULTS", "LEVELS", "Level", "MAX_HISTORY", "MAX_VEHICLES", "MAX_WINDOW_S",
           "MeasurementState", "ModeStatus", "MonitorSettings", "Prediction",
           "PredictionHistory", "Predictor", "SolveSchedule", "TrafficState",
           "WindowedMeasurements", "WindowStats", "compare", "diagnostics_report",
           "parse_parameters", "validate_measured"]
