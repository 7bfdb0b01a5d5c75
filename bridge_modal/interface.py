"""The nodes' interface in one table: node names, topics, services and parameters (names,
types, defaults, ranges, read-only).

Pure data, on the ground floor: the settings validate by it, the nodes declare by it
(``ros/node.py``, ``ros/identifier.py``), the recorder and the replays name topics by it,
and ``docs/interfaces.md`` is generated from it (``python -m bridge_modal.interface``; a test
checks the file is current). Tests spell topic names out themselves: they are the spec.
"""

from __future__ import annotations

from dataclasses import dataclass

MONITOR_NODE = "bridge_modal_monitor"
IDENTIFIER_NODE = "bridge_modal_identifier"

# Topic names (relative, so namespaces and remaps apply; /diagnostics is global, as
# diagnostic_aggregator expects).
POSITIONS = "traffic/vehicle_positions"
VEHICLE_PARAMETERS = "traffic/vehicle_parameters"
MEASURED = "modal/measured_frequencies"
IDENTIFIED = "modal/identified_modes"
TEMPERATURE = "environment/temperature"
PREDICTED = "modal/predicted_frequencies"
DIAGNOSTICS = "/diagnostics"


def imu_topic(sensor: str) -> str:
    """The accelerometer topic of sensor ``sensor`` (relative)."""
    return f"sensors/{sensor}/imu"


@dataclass(frozen=True)
class Topic:
    """One topic or service of a node: its name, type, direction ("in", "out", "service"),
    QoS as subscribed or published, and what it carries."""

    name: str
    type_name: str
    direction: str
    qos: str
    text: str


@dataclass(frozen=True)
class Param:
    """One node parameter.

    Attributes:
        name: as declared (``ros2 param``).
        kind: "double", "integer", "string", "bool", "double[]", "integer[]" or "string[]".
        default: its value when not given (None: it must be given, or it is optional and off).
        text: what it means, with its unit.
        low, high, low_open: the allowed range of a number (None: any); ``low_open``: the low
            bound itself is excluded.
        read_only: fixed once the node runs (files it opens once, the sensors it listens to).
    """

    name: str
    kind: str
    default: object
    text: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    read_only: bool = False


#: The longest measurement window the monitor keeps predictions for (s): two hours.
MAX_WINDOW_S = 7200.0
#: Most training windows kept (a year of 10-minute windows).
MAX_TRAINING = 60_000

MONITOR_TOPICS: tuple[Topic, ...] = (
    Topic(POSITIONS, "sensor_msgs/JointState", "in",
          "best effort (hears reliable and best-effort publishers)",
          "`name[i]` vehicle id, `position[i]` x of wheel 1 (m); `header.stamp` the layout "
          "time. Each message is the whole layout: an absent vehicle has left."),
    Topic(VEHICLE_PARAMETERS, "diagnostic_msgs/DiagnosticArray", "in",
          "reliable + transient local (latched announcements), reliable volatile and best "
          "effort (any announcer is heard)",
          "one status per vehicle: `name` = id, `values` = scenario keys as SI decimal strings "
          "and/or `class` naming an entry of the classes file; later messages update earlier "
          "ones per id"),
    Topic(MEASURED, "std_msgs/Float64MultiArray", "in", "best effort (hears both kinds)",
          "measured bridge frequencies, Hz, ascending (from the OMA pipeline); compared with "
          "the prediction of the moment, or over the `measurement_window_s` before it"),
    Topic(IDENTIFIED, "diagnostic_msgs/DiagnosticArray", "in",
          "best effort (any publisher) and reliable + transient local (the identifier's "
          "history); a window heard twice is judged once",
          "`modal_identifier`'s stamped output: compared with the prediction averaged over its "
          "window (see `docs/oma.md`)"),
    Topic(TEMPERATURE, "sensor_msgs/Temperature", "in", "best effort",
          "deck temperature, °C, one or more sensors told apart by `header.frame_id`: the "
          "baseline's input"),
    Topic("~/start_training, ~/stop_training", "std_srvs/Trigger", "service", "—",
          "collect healthy windows; fit the baseline and save it to `baseline_file`"),
    Topic("~/record_intervention", "std_srvs/Trigger", "service", "—",
          "a known intervention (maintenance, a new sensor): the drift index and persistence "
          "restart and a new training segment starts"),
    Topic(PREDICTED, "std_msgs/Float64MultiArray", "out", "reliable, volatile",
          "the loaded frequencies of the `modes` lowest bridge modes, Hz, ascending, after "
          "every re-solve"),
    Topic(DIAGNOSTICS, "diagnostic_msgs/DiagnosticArray", "out", "reliable, volatile",
          "stamped with the node's clock: `…: solver` (layout stamp, vehicles on deck, solve "
          "time, count verified, last problem), `…: mode i` (predicted, bare, measured Hz; "
          "deviation %; traffic shift %; traffic-compensated measured), with a baseline "
          "`…: health` (state, T² and its limit, z per mode), after the first identified "
          "window `…: spans` (each span's EI change ± σ, the attribution; `docs/spans.md`)"),
)

IDENTIFIER_TOPICS: tuple[Topic, ...] = (
    Topic(imu_topic("<name>"), "sensor_msgs/Imu", "in", "best effort, read raw",
          "each sensor's vertical acceleration (`linear_acceleration.z`, m/s²), stamped"),
    Topic(POSITIONS, "sensor_msgs/JointState", "in", "best effort",
          "with a bridge: where the vehicles are, for traffic-aware identification"),
    Topic(VEHICLE_PARAMETERS, "diagnostic_msgs/DiagnosticArray", "in",
          "reliable, transient local and volatile", "with a bridge: the vehicles' wheelbases"),
    Topic(IDENTIFIED, "diagnostic_msgs/DiagnosticArray", "out",
          "reliable + transient local (the last 20 windows, for a late joiner)",
          "per window: each mode's frequency, σ, damping, shape at the sensors, the window's "
          "stamps and the segments used (`io/identified.py`)"),
    Topic(MEASURED, "std_msgs/Float64MultiArray", "out", "reliable, volatile",
          "the window's frequencies, Hz, ascending (for a plain consumer)"),
    Topic(DIAGNOSTICS, "diagnostic_msgs/DiagnosticArray", "out", "reliable, volatile",
          "the identifier's status: windows done, sensors silent, the last problem"),
)

_BRIDGE = (
    Param("bridge.spans", "double[]", None, "span lengths, m, left to right"),
    Param("bridge.flexural_rigidity", "double[]", None, "EI, N·m²: one value or one per span"),
    Param("bridge.mass_per_length", "double[]", None,
          "mass per length, kg/m: one value or one per span"),
)

MONITOR_PARAMETERS: tuple[Param, ...] = _BRIDGE + (
    Param("modes", "integer", 5, "bridge modes whose loaded frequencies to publish", 1, 100),
    Param("vehicle_classes_file", "string", "", "YAML of named vehicle parameter sets"),
    Param("default_vehicle_class", "string", "",
          "class for vehicles whose parameters never arrived (empty: such a layout is "
          "rejected)"),
    Param("max_solve_rate_hz", "double", 20.0,
          "at most this many solves per second, in phase with the input", 0.0, 1000.0, True),
    Param("position_tolerance_m", "double", 0.05,
          "a vehicle moving less than this is not a new layout, m", 0.0, 10.0),
    Param("warn_deviation_percent", "double", 1.0,
          "|measured − predicted| / predicted at which a mode is WARN, %", 0.0, 100.0, True),
    Param("error_deviation_percent", "double", 3.0,
          "|measured − predicted| / predicted at which a mode is ERROR, %", 0.0, 100.0, True),
    Param("measurement_timeout_s", "double", 10.0,
          "no measurement for this long makes the modes STALE, s", 0.0, 86400.0, True),
    Param("measurement_window_s", "double", 0.0,
          "a plain measured array covers this long before its layout, s (0: that instant)",
          0.0, MAX_WINDOW_S),
    Param("record_path", "string", "",
          "record every input and output topic to this MCAP file (empty: off)",
          read_only=True),
    Param("baseline_file", "string", "",
          "the healthy baseline (JSON; empty: fixed percentages instead)", read_only=True),
    Param("baseline_model", "string", "temperature",
          "baseline to train: temperature (linear + freezing hinge), factor (PCA), mean"),
    Param("baseline_factors", "integer", 1, "factor model: retained components", 1, 99),
    Param("false_alarm_days", "double", 30.0,
          "stated false-alarm rate: one per this many days", 0.0, 36500.0, True),
    Param("alarm_persistence", "integer[]", [2, 3],
          "[k, n]: alarm when k of the last n windows exceed their limit"),
    Param("ewma_lambda", "double", 0.1,
          "drift index: weight of the newest window in the residuals' EWMA (0: off)",
          0.0, 0.99),
    Param("baseline_training_windows", "integer", 0,
          "> 0: with no baseline, train at start and fit after this many windows",
          0, MAX_TRAINING),
    Param("temperature_timeout_s", "double", 3600.0,
          "a temperature sensor silent this long before a window's end is stale, s",
          0.0, 7 * 86400.0, True),
    Param("history_file", "string", "",
          "every judged window kept in this SQLite file, one per bridge (empty: off)",
          read_only=True),
    Param("bridge_id", "string", "",
          "the bridge's id: hardware_id of every /diagnostics status (empty: the node's full "
          "name)", read_only=True),
)

IDENTIFIER_PARAMETERS: tuple[Param, ...] = (
    Param("sensors", "string[]", ["a1"],
          "accelerometer names: topic sensors/<name>/imu each", read_only=True),
    Param("sensor_positions_m", "double[]", [0.0],
          "x of each sensor along the deck from its left end, m", read_only=True),
    Param("sample_rate_hz", "double", 100.0, "the sensors' sample rate, Hz"),
    Param("window_s", "double", 600.0, "identification window, s"),
    Param("window_overlap", "double", 0.5, "overlap of consecutive windows, 0…0.95"),
    Param("f_min_hz", "double", 0.3, "lowest frequency identified, Hz"),
    Param("f_max_hz", "double", 0.0,
          "highest frequency identified, Hz (0: 0.4 × sample rate, or the model's band)"),
    Param("max_order", "integer", 60, "highest SSI model order"),
    Param("silence_timeout_s", "double", 10.0,
          "a sensor this far behind the others is left out of a window, s"),
    Param("bridge.spans", "double[]", None,
          "span lengths, m, left to right (with EI and m: model-guided)", read_only=True),
    Param("bridge.flexural_rigidity", "double[]", None, "EI per span (or one for all), N·m²",
          read_only=True),
    Param("bridge.mass_per_length", "double[]", None,
          "mass per length per span (or one for all), kg/m", read_only=True),
    Param("modes", "integer", 5, "bare modes the model guides (with a bridge)",
          read_only=True),
    Param("bridge_id", "string", "",
          "the bridge's id: hardware_id of the /diagnostics status (empty: the node's full "
          "name)", read_only=True),
    Param("traffic_aware", "bool", True,
          "with a bridge: identify from the samples when traffic/vehicle_positions left the "
          "deck empty, when there are enough (false: always the whole window)"),
    Param("vehicle_length_m", "double", 20.0,
          "traffic-aware: the wheelbase assumed for a vehicle whose own was not announced on "
          "traffic/vehicle_parameters, m"),
)


def _value(v: object) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, str):
        return f'"{v}"' if v == "" else v
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    return f"{v:g}" if isinstance(v, float) else str(v)


def _range(p: Param) -> str:
    if p.low is None:
        return ""
    return f"{'(' if p.low_open else '['}{p.low:g}, {p.high:g}]"


def markdown() -> str:
    """``docs/interfaces.md``: every node's topics and parameters, from the tables above."""
    out = ["# Interfaces", "",
           "Generated from `bridge_modal/interface.py` by `python -m bridge_modal.interface` "
           "(a test checks it is current). Topic names are relative, so namespaces and remaps "
           "apply; `/diagnostics` is global.", ""]
    for title, node, topics, params in (
            ("The monitor", MONITOR_NODE, MONITOR_TOPICS, MONITOR_PARAMETERS),
            ("The identifier", IDENTIFIER_NODE, IDENTIFIER_TOPICS, IDENTIFIER_PARAMETERS)):
        out += [f"## {title}: `{node}`", "",
                "| topic | type | direction | QoS | content |", "|---|---|---|---|---|"]
        out += [f"| `{t.name}` | {t.type_name} | {t.direction} | {t.qos} | {t.text} |"
                for t in topics]
        out += ["", "| parameter | type | default | range | set at start only | meaning |",
                "|---|---|---|---|---|---|"]
        out += [f"| `{p.name}` | {p.kind} | {_value(p.default)} | {_range(p)} | "
                f"{'yes' if p.read_only else ''} | {p.text.replace('|', chr(92) + '|')} |"
                for p in params]
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    import sys
    from pathlib import Path
    target = Path(__file__).resolve().parents[1] / "docs" / "interfaces.md"
    if "--check" in sys.argv[1:]:
        sys.exit(0 if target.read_text() == markdown() else 1)
    target.write_text(markdown())
    print(f"wrote {target}")
