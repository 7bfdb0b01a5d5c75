"""Online monitoring, free of ROS: one state machine for the node and the offline replay.

* :mod:`~bridge_modal.monitoring.monitor` — the monitor itself: messages in as plain data,
  what to publish out; the node, the lifecycle node and the offline replay only convert.
* its parts, one noun each: :mod:`~.settings` (parameters), :mod:`~.traffic` (vehicles and
  layouts), :mod:`~.schedule` (the solve-rate cap), :mod:`~.predictor` (layout → loaded
  frequencies), :mod:`~.windows` (predictions over a window), :mod:`~.measurement` (pairing,
  judging, keeping), :mod:`~.compare` (grading each mode), :mod:`~.diagnostics` (statuses).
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
from bridge_modal.monitoring.compare import ModeStatus, compare, validate_measured
from bridge_modal.monitoring.diagnostics import diagnostics_report
from bridge_modal.monitoring.measurement import MeasurementState
from bridge_modal.monitoring.predictor import Prediction, Predictor
from bridge_modal.monitoring.schedule import SolveSchedule
from bridge_modal.interface import MAX_WINDOW_S
from bridge_modal.monitoring.settings import DEFAULTS, MonitorSettings
from bridge_modal.monitoring.traffic import MAX_VEHICLES, TrafficState, parse_parameters
from bridge_modal.monitoring.windows import (MAX_HISTORY, PredictionHistory,
                                             WindowedMeasurements, WindowStats)

__all__ = ["DEFAULTS", "LEVELS", "Level", "MAX_HISTORY", "MAX_VEHICLES", "MAX_WINDOW_S",
           "MeasurementState", "ModeStatus", "MonitorSettings", "Prediction",
           "PredictionHistory", "Predictor", "SolveSchedule", "TrafficState",
           "WindowedMeasurements", "WindowStats", "compare", "diagnostics_report",
           "parse_parameters", "validate_measured"]
