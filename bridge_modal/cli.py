"""The ``bridge-modal`` command.

``bridge-modal solve SCENARIO [--modes N | --max-frequency-hz F] [--method exact|fe] [--json]``
``bridge-modal replay BAG --config CONFIG [--out DIR]`` (offline, no DDS)
``bridge-modal replay BAG --publish [--rate R] [--loop] [--clock] [--topic T ...]``
``bridge-modal report BAG [--config CONFIG] [--png FILE] [--csv FILE]`` (a recorded node run)
``bridge-modal recover IN.mcap OUT.mcap``
``bridge-modal stack CONFIG… [--namespace NS] [--record PATH]`` (identifier + monitor as one
supervised group, over DDS)
``bridge-modal identify FILE [--rate HZ] [--f-min HZ] [--f-max HZ] [--config CONFIG |
--scenario FILE] [--positions X,…] [--plot PNG] [--json]`` (operational modal analysis of a
.npy/.csv/.mat (samples × channels) or of a bag's sensor_msgs/Imu topics; model-guided with a
bridge)
``bridge-modal monitor BAG… --config CONFIG [--identifier-config ICFG] [--positions X,…]
[--baseline FILE] --out DIR`` (identifier and monitor offline on a recording: windows.csv,
outputs.mcap, monitor.png)
``bridge-modal simulate RUN --out DIR [--plot] [--overwrite]`` (the digital twin: a bag of
accelerations, temperature and traffic)
``bridge-modal baseline fit INPUT… --out FILE [--model temperature|factor|mean]`` and
``bridge-modal baseline check FILE INPUT… [--chart PNG] [--csv FILE]`` (healthy baseline,
alarms at a stated false-alarm rate; inputs are tracked or slot CSVs, or bags with --config)
``bridge-modal vehicle-frequencies SCENARIO [--plot FILE] [--json]`` (the paper's Table 4)
``bridge-modal modes SCENARIO [--modes N] [--plot FILE]`` (Figs. 5–7)
``bridge-modal sweep SCENARIO --vehicle ID [--vehicle ID …] --from X0 --to X1 --step DX
[--jobs N] [--csv FILE] [--plot FILE]`` (Figs. 8–9, Eq. 61)

Errors in the input print one line, ``bridge-modal: error: …`` naming the field and the value,
and exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from typing import Any, Sequence

from bridge_modal.errors import BridgeModalError


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line on stderr and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"bridge-modal: error: {message}\n")
        raise SystemExit(2)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _floats(text: str) -> list[float]:
    try:
        out = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected numbers separated by commas, got "
                                         f"{text!r}") from None
    if not all(math.isfinite(v) for v in out):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    return out


def _number_type(ok, what: str):
    """An argparse type: a float for which ``ok(value)`` holds, else "expected {what}"."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        if not ok(value):
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value
    return parse


_positive_float = _number_type(lambda v: 0 < v < float("inf"), "a positive number")
_unit_float = _number_type(lambda v: 0.0 <= v <= 1.0, "a number in 0…1")
_band_percent = _number_type(lambda v: 0.0 < v <= 50.0, "per cent in (0, 50]")


def _add_solve(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal solve``."""
    p = sub.add_parser("solve", help="natural frequencies and modes of a scenario file")
    p.add_argument("scenario", help="scenario file (.yaml, .yml or .json)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--modes", type=_positive_int, help="number of lowest modes (default 10)")
    group.add_argument("--max-frequency-hz", type=_positive_float,
                       help="every mode below this frequency (Hz)")
    p.add_argument("--method", choices=("exact", "fe"), default="exact",
                   help="exact dynamic stiffness (default) or finite elements")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _add_replay(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal replay``."""
    p = sub.add_parser("replay", help="replay a traffic bag: offline through the monitor, or "
                                      "onto the ROS graph with --publish")
    p.add_argument("bag", help="MCAP bag (rosbag2 layout)")
    p.add_argument("--config", help="node config file (--params-file YAML), offline replay")
    p.add_argument("--out", help="output folder of an offline replay (default out/<bag name>)")
    p.add_argument("--overwrite", action="store_true", help="replace output files that exist")
    p.add_argument("--publish", action="store_true",
                   help="publish the bag onto the ROS graph with its original timing")
    p.add_argument("--rate", type=_positive_float, default=1.0, help="time scale (--publish)")
    p.add_argument("--loop", action="store_true", help="start over at the end (--publish)")
    p.add_argument("--clock", action="store_true", help="also publish /clock (--publish)")
    p.add_argument("--topic", action="append", help="only this topic (repeatable; --publish)")
    p.add_argument("--wait-subscribers", type=_positive_float, metavar="SECONDS",
                   help="first wait until every topic has a subscriber (--publish)")


def _add_report(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal report``."""
    p = sub.add_parser("report", help="table and plot of a recorded node run (/diagnostics)")
    p.add_argument("bag", help="MCAP file recorded by the node (record_path)")
    p.add_argument("--config", help="node config file, for the warn/error levels in the plot")
    p.add_argument("--node", help="whose statuses, e.g. /bridge_a/bridge_modal_monitor "
                                  "(default: the only monitor in the bag)")
    p.add_argument("--png", help="write the plot here")
    p.add_argument("--csv", help="write the rows here")
    p.add_argument("--overwrite", action="store_true", help="replace output files that exist")


def _add_vehicle_frequencies(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal vehicle-frequencies``."""
    p = sub.add_parser("vehicle-frequencies",
                       help="each vehicle on rigid ground (the paper's Table 4)")
    p.add_argument("scenario")
    p.add_argument("--plot", help="write a PNG of the frequencies against the bridge's first")
    p.add_argument("--overwrite", action="store_true", help="replace output files that exist")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _add_modes(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal modes``."""
    p = sub.add_parser("modes", help="bare and loaded bridge mode shapes (Figs. 5–7)")
    p.add_argument("scenario")
    p.add_argument("--modes", type=_positive_int, default=3, help="bridge modes (default 3)")
    p.add_argument("--plot", help="write the shapes side by side to this PNG")
    p.add_argument("--overwrite", action="store_true", help="replace output files that exist")


def _add_sweep(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal sweep``."""
    p = sub.add_parser("sweep", help="move one vehicle across the deck: first bridge "
                                     "frequency and VIINF at each position (Fig. 9)")
    p.add_argument("scenario")
    p.add_argument("--vehicle", action="append", required=True,
                   help="id of the vehicle to move (repeat for one curve per vehicle)")
    p.add_argument("--from", dest="x0", type=float, required=True, help="first x of wheel 1, m")
    p.add_argument("--to", dest="x1", type=float, required=True, help="last x of wheel 1, m")
    p.add_argument("--step", type=float, required=True, help="step, m")
    p.add_argument("--jobs", type=_positive_int, default=1, help="processes (default 1)")
    p.add_argument("--csv", help="write every point here")
    p.add_argument("--plot", help="write the Fig. 9 style PNG here")
    p.add_argument("--overwrite", action="store_true", help="replace output files that exist")


def _add_simulate(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal simulate``."""
    p = sub.add_parser("simulate", help="the digital twin: simulate a run file (time-domain "
                                        "vehicle-bridge interaction) into DIR/run.mcap")
    p.add_argument("run", help="twin run file (.yaml, .yml or .json)")
    p.add_argument("--out", required=True, help="output folder (created if missing)")
    p.add_argument("--plot", action="store_true",
                   help="also DIR/run.png: accelerations and a spectrogram with the exact "
                        "loaded bridge frequencies over it")
    p.add_argument("--overwrite", action="store_true",
                   help="replace DIR/run.mcap (and run.png) if they exist")
    p.add_argument("--json", action="store_true", help="print a JSON summary")


def _add_identify(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal identify``."""
    p = sub.add_parser("identify", help="natural frequencies, damping and uncertainty from "
                                        "measured accelerations (SSI-cov, automated)")
    p.add_argument("file", help=".npy or .csv (samples × channels), or an MCAP bag with "
                                "sensor_msgs/Imu topics")
    p.add_argument("--rate", type=_positive_float, help="sample rate, Hz (required for "
                                                        ".npy/.csv; from the stamps of a bag)")
    p.add_argument("--f-min", type=_positive_float, default=0.3, help="lowest frequency, Hz")
    p.add_argument("--f-max", type=_positive_float, help="highest frequency, Hz "
                                                         "(default 0.4 × rate)")
    p.add_argument("--max-order", type=_positive_int, default=60, help="highest model order")
    model = p.add_mutually_exclusive_group()
    model.add_argument("--config", help="monitor node config: its bridge and modes guide the "
                                        "identification")
    model.add_argument("--scenario", help="scenario file: its bridge guides the identification")
    p.add_argument("--modes", type=_positive_int, help="bare modes that guide (default: the "
                                                       "config's, or 5)")
    p.add_argument("--positions", type=_floats, metavar="X1,X2,…",
                   help="sensor positions along the deck, m from its left end, one per channel "
                        "(a bag's metadata may hold them)")
    p.add_argument("--plot", metavar="PNG", help="stabilisation diagram and identified shapes")
    p.add_argument("--overwrite", action="store_true", help="replace output files that exist")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _add_monitor(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal monitor``."""
    p = sub.add_parser("monitor", help="identifier and monitor offline on a recording of "
                                       "accelerations and traffic: a verdict per window and mode")
    p.add_argument("bags", nargs="+", metavar="BAG", help="MCAP bag(s) of one recording")
    p.add_argument("--config", required=True, help="monitor node config (--params-file YAML)")
    p.add_argument("--identifier-config", help="identifier node config (default: the "
                                               "recording's sensors, rate and metadata)")
    p.add_argument("--positions", type=_floats, metavar="X1,X2,…",
                   help="sensor positions, m from the deck's left end, in the sensors' name "
                        "order (without --identifier-config, when the bag does not hold them)")
    p.add_argument("--window-s", type=_positive_float,
                   help="identification window, s (without --identifier-config; default 600, "
                        "or a third of a shorter recording)")
    p.add_argument("--baseline", help="baseline file: levels from its per-mode limits")
    p.add_argument("--whole-windows", action="store_true",
                   help="identify every window whole (traffic_aware, on by default with a "
                        "bridge, off)")
    p.add_argument("--history", metavar="FILE",
                   help="also keep every judged window in this SQLite window history (created, "
                        "or appended to: the same windows are not stored twice)")
    p.add_argument("--max-solve-rate", type=float, metavar="HZ",
                   help="solves per second of layout time (default: the config's "
                        "max_solve_rate_hz, as the node; 2 is enough for window statistics)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--overwrite", action="store_true",
                   help="replace windows.csv, outputs.mcap, monitor.png, spans.csv and "
                        "spans.png in --out")


def _add_baseline(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal baseline``."""
    p = sub.add_parser("baseline", help="healthy baseline and alarms: fit from windows of "
                                        "healthy operation, check new windows against it")
    bsub = p.add_subparsers(dest="action", required=True, parser_class=_Parser)
    for name, text in (("fit", "learn a baseline (temperature model, factor model or mean)"),
                       ("check", "judge windows against a baseline: alarms, realised "
                                 "false-alarm rate, control chart")):
        q = bsub.add_parser(name, help=text)
        if name == "check":
            q.add_argument("baseline", help="baseline file (JSON, from `baseline fit` or the "
                                            "node)")
        q.add_argument("inputs", nargs="+", help="windows: tracked or slot CSV, or MCAP bags "
                                                 "(with --config)")
        q.add_argument("--config", help="node config file (bags: the monitor's settings; "
                                        "also the bridge the baseline belongs to)")
        q.add_argument("--temperature", help="CSV of temperatures joined on the time column")
        q.add_argument("--modes-near", help="slot CSV: reference frequencies, Hz, comma "
                                            "separated (default: fit: found in the windows "
                                            "from --from to --until; check: the baseline's)")
        q.add_argument("--min-mpc", type=_unit_float, default=None,
                       help="slot CSV: leave out poles with a lower MPC (default 0; check: "
                            "the baseline's)")
        q.add_argument("--match-band", type=_band_percent, default=None, metavar="PERCENT",
                       help="slot CSV: a pole is a mode when within this many per cent of its "
                            "reference (default 3; check: the baseline's)")
        q.add_argument("--from", dest="t_from", help="only windows from this time (s or ISO)")
        q.add_argument("--until", help="only windows before this time (s or ISO)")
        q.add_argument("--false-alarm-days", type=_positive_float, default=30.0,
                       help="stated rate: one false alarm per this many days (default 30)")
        q.add_argument("--persistence", type=_positive_int, nargs=2, default=(2, 3),
                       metavar=("K", "N"), help="alarm when K of the last N windows exceed "
                                                "(default 2 3)")
        q.add_argument("--ewma-lambda", type=_unit_float, default=None, metavar="LAMBDA",
                       help="the drift index's weight of the newest window (default: the "
                            "config's, else 0.1; 0: no drift index)")
        q.add_argument("--json", action="store_true", help="print one JSON object")
        if name == "fit":
            q.add_argument("--refuse-unsupported", action="store_true",
                           help="exit 2 (writing nothing) when the stated rate is below what "
                                "the training holds")
            q.add_argument("--out", required=True, help="baseline file to write (JSON)")
            q.add_argument("--model", choices=("temperature", "factor", "mean"),
                           default="temperature", help="default temperature")
            q.add_argument("--factors", type=_positive_int, default=1,
                           help="factor model: retained components (default 1)")
            q.add_argument("--replace", action="store_true",
                           help="if --out exists, rename it aside (never deleted) and write")
        else:
            q.add_argument("--chart", help="write the control chart (PNG) here")
            q.add_argument("--csv", help="write every window's residuals here")
            q.add_argument("--overwrite", action="store_true",
                           help="replace --chart and --csv if they exist")
            q.add_argument("--intervention", action="append", default=[], metavar="TIME",
                           help="a known intervention (maintenance, a new sensor) at this "
                                "time (s or ISO): the drift index and persistence restart "
                                "(repeatable)")


def _add_history(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal history``."""
    p = sub.add_parser("history", help="a monitor's window history (history_file): summary, "
                                       "trend plot, CSV")
    p.add_argument("file", help="the SQLite history the node (history_file) or `monitor "
                                "--history` wrote")
    p.add_argument("--png", help="write the trend plot here")
    p.add_argument("--csv", help="write every window here")
    p.add_argument("--overwrite", action="store_true", help="replace output files that exist")
    p.add_argument("--json", action="store_true", help="print one JSON object")


def _add_call(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal call``."""
    p = sub.add_parser("call", help="call a std_srvs/Trigger service of a running node (what "
                                    "`ros2 service call NAME std_srvs/srv/Trigger` does)")
    p.add_argument("service", help="e.g. /bridge_modal_monitor/record_intervention")
    p.add_argument("--timeout", type=_positive_float, default=10.0,
                   help="seconds to wait for the server (default 10)")


def _add_lifecycle(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal lifecycle``."""
    p = sub.add_parser("lifecycle", help="change or read a managed node's lifecycle state (what "
                                         "`ros2 lifecycle set/get` does)")
    p.add_argument("node", help="e.g. /bridge_modal_monitor")
    p.add_argument("transition", choices=("get", "configure", "activate", "deactivate",
                                          "cleanup", "shutdown"))
    p.add_argument("--timeout", type=_positive_float, default=10.0,
                   help="seconds to wait for the node (default 10)")


def _add_stack(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal stack``."""
    p = sub.add_parser("stack", help="the identifier and the monitor as one supervised group "
                                     "(what launch/monitor.launch.py starts)")
    p.add_argument("configs", nargs="+", help="params files: the identifier is started when "
                                              "one holds its sensors, the monitor always")
    p.add_argument("--namespace", default="", help="run both nodes in this namespace")
    p.add_argument("--record", default="", metavar="PATH",
                   help="the monitor records its topics to this MCAP (never over a file)")


def _add_recover(sub: "argparse._SubParsersAction") -> None:
    """The arguments of ``bridge-modal recover``."""
    p = sub.add_parser("recover", help="make a valid MCAP of a truncated one")
    p.add_argument("src", help="truncated MCAP file")
    p.add_argument("dst", help="recovered file to write")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``bridge-modal``."""
    parser = _Parser(prog="bridge-modal",
                     description="Natural frequencies of a continuous bridge under vehicles.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    _add_solve(sub)
    _add_replay(sub)
    _add_report(sub)
    _add_vehicle_frequencies(sub)
    _add_modes(sub)
    _add_sweep(sub)
    _add_simulate(sub)
    _add_identify(sub)
    _add_monitor(sub)
    _add_baseline(sub)
    _add_history(sub)
    _add_call(sub)
    _add_lifecycle(sub)
    _add_stack(sub)
    _add_recover(sub)
    return parser


def _table(result, scenario, path: str) -> str:
    b = scenario.bridge
    spans = " + ".join(f"{s:g}" for s in b.spans)
    lines = [f"{path}: {len(b.spans)} span(s) ({spans} m), "
             f"{len(result.vehicles_on_deck)} vehicle(s) on the deck, method {result.method}",
             "",
             f"{'#':>3}  {'f (Hz)':>12}  {'omega (rad/s)':>14}  {'bridge share':>12}  kind",
             ]
    for i, m in enumerate(result.modes, 1):
        lines.append(f"{i:>3}  {m.frequency_hz:>12.6f}  {m.omega_rad_s:>14.6f}  "
                     f"{m.bridge_energy_fraction:>12.3f}  {m.kind}")
    lines.append("")
    if result.count_verified:
        lines.append(f"complete: the eigenvalue count below {result.count_limit_rad_s:.6g} rad/s "
                     f"is {result.count_at_limit}, the number of modes listed up to it")
    else:
        lines.append("NOT proved complete: " + (
            f"count {result.count_at_limit} at {result.count_limit_rad_s:.6g} rad/s"
            if result.count_at_limit >= 0 else "no count was made"))
    if result.vehicles_left_out:
        lines.append("left out: " + ", ".join(f"{k} ({v})" for k, v in
                                              result.vehicles_left_out.items()))
    if result.wheels_on_ground:
        lines.append("wheels on rigid ground: " + ", ".join(result.wheels_on_ground))
    for p in result.problems:
        lines.append(f"note: {p}")
    return "\n".join(lines)


def _cmd_solve(args: argparse.Namespace) -> int:
    import bridge_modal

    scenario = bridge_modal.load_scenario(args.scenario)
    result = bridge_modal.solve(scenario, args.modes, max_frequency_hz=args.max_frequency_hz,
                                method=args.method)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(_table(result, scenario, args.scenario))
    return 0


def _progress(total: int | None, desc: str):
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit="msg", disable=None, leave=False)


def _cmd_replay(args: argparse.Namespace) -> int:
    from pathlib import Path

    from bridge_modal.errors import BridgeModalError
    if args.publish:
        return _replay_publish(args)
    if not args.config:
        raise BridgeModalError("replay: --config is required for an offline replay "
                               "(or use --publish)")
    import time

    from bridge_modal.workflows.node_config import load_monitor_settings
    from bridge_modal.replay import count_messages, replay
    from bridge_modal.report import plot, summary_table, write_csv

    if not Path(args.bag).is_file():
        # Before any output is made: a missing bag leaves no empty outputs.mcap behind.
        raise BridgeModalError(f"bag: no such file {args.bag!r}")
    settings = load_monitor_settings(args.config)
    out = Path(args.out) if args.out else Path("out") / Path(args.bag).stem
    t0 = time.perf_counter()
    with _progress(count_messages(args.bag), "replay") as bar:
        def stream(messages):
            for m in messages:
                bar.update(1)
                yield m
        result = replay(args.bag, settings, outputs=out / "outputs.mcap", progress=stream)
    elapsed = time.perf_counter() - t0
    _warn_damaged(args.bag, result.damaged, "replayed")
    if result.imu_messages and not result.measurements:
        raise BridgeModalError(
            f"replay: {args.bag!r} holds accelerations ({result.imu_messages} Imu messages) "
            f"but no measured frequencies; identify and judge them with `bridge-modal monitor "
            f"{args.bag} --config {args.config} --out DIR`")
    if not result.rows:
        raise BridgeModalError(f"replay: {args.bag!r}: no layout could be solved"
                               + (f" ({result.problems[0]})" if result.problems else ""))
    write_csv(result.rows, out / "predictions.csv")
    plot(result.rows, out / "plot.png", warn_percent=settings.warn_deviation_percent,
         error_percent=settings.error_deviation_percent,
         title=f"{Path(args.bag).name} (offline replay)")
    print(summary_table(result.rows))
    print(f"\n{result.messages} messages, {len(result.predictions)} layouts solved in "
          f"{elapsed:.1f} s; {len(result.problems)} input problem(s)")
    for text in result.problems[:5]:
        print(f"problem: {text}")
    if result.assessments:
        from bridge_modal.monitoring.health import summarise
        summ = summarise(result.assessments)
        print(f"health: {summ.assessed} of {summ.windows} windows assessed against "
              f"{settings.health.baseline_file}; {summ.exceeded} beyond a limit, "
              f"{summ.alarm_windows} in alarm ({summ.episodes} episode(s))")
    print(f"wrote {out / 'predictions.csv'}, {out / 'outputs.mcap'}, {out / 'plot.png'}")
    return 0


def _warn_damaged(bag: str, damaged: Sequence[str], done: str) -> None:
    """One warning line per corrupted part of ``bag`` that was skipped."""
    for text in damaged:
        sys.stderr.write(f"bridge-modal: warning: bag {bag!r}: {text}; {done} the rest\n")


def _replay_publish(args: argparse.Namespace) -> int:
    import signal

    import rclpy

    from bridge_modal.ros.player import Player
    from bridge_modal.ros.runner import STOP_SIGNALS
    # Our own stop flag, not rclpy's handlers: rclpy's would shut the context down under the
    # player (the drain then raised RCLError) and the play loop would only notice when the
    # next message fell due (minutes, across a gap in the recording).
    stopped = []
    previous = {sig: signal.signal(sig, lambda *_: stopped.append(True))
                for sig in STOP_SIGNALS}
    rclpy.init(args=None, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("bridge_modal_player")
    try:
        damaged: list[str] = []
        player = Player(node, args.bag, topics=args.topic, clock=args.clock, damaged=damaged)
        _warn_damaged(args.bag, damaged, "publishing")
        if args.wait_subscribers and not player.wait_for_subscribers(args.wait_subscribers):
            sys.stderr.write("bridge-modal: warning: not every topic has a subscriber; "
                             "playing anyway\n")
        with _progress(None if args.loop else len(player.messages), "publish") as bar:
            sent = player.play(rate=args.rate, loop=args.loop, on_progress=bar.update,
                               stop=lambda: bool(stopped))
        if not player.drain(0.5 if stopped else 2.0):
            sys.stderr.write("bridge-modal: warning: some subscribers did not acknowledge the "
                             "last messages\n")
        print(f"published {sent} messages from {args.bag}" + (" (stopped)" if stopped else ""))
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from bridge_modal.monitoring import DEFAULTS
    from bridge_modal.report import plot, rows_from_bag, summary_table, write_csv

    warn, error = DEFAULTS["warn_deviation_percent"], DEFAULTS["error_deviation_percent"]
    if args.config:
        from bridge_modal.workflows.node_config import load_monitor_settings
        settings = load_monitor_settings(args.config)
        warn, error = settings.warn_deviation_percent, settings.error_deviation_percent
    damaged: list[str] = []
    rows = rows_from_bag(args.bag, args.node, damaged=damaged)
    _warn_damaged(args.bag, damaged, "reported")
    print(summary_table(rows))
    if args.csv:
        write_csv(rows, args.csv)
        print(f"wrote {args.csv}")
    if args.png:
        plot(rows, args.png, warn_percent=warn, error_percent=error,
             title=f"{args.bag} (recorded node outputs)")
        print(f"wrote {args.png}")
    return 0


def _cmd_vehicle_frequencies(args: argparse.Namespace) -> int:
    import bridge_modal
    from bridge_modal.studies import plot_vehicle_frequencies, vehicle_frequencies

    scenario = bridge_modal.load_scenario(args.scenario)
    w0, table = vehicle_frequencies(scenario)
    if args.json:
        print(json.dumps({"bridge_first_rad_s": w0, "vehicles": [
            {"id": r.id, "omega_rad_s": list(r.omega_rad_s), "nearest_rad_s": r.nearest_rad_s,
             "expected_shift": "raises" if r.expected_shift == "+" else "lowers"}
            for r in table]}, indent=2))
    else:
        print(f"{args.scenario}: each vehicle with its tyre contacts held fixed (rad/s); "
              f"bare bridge first frequency {w0:.4f} rad/s")
        print(f"\n{'vehicle':>12}  {'ω1':>9}  {'ω2':>9}  {'ω3':>9}  {'ω4':>9}   nearest to ω₀¹"
              "   paper's rule")
        for r in table:
            rule = "raises ω¹" if r.expected_shift == "+" else "lowers ω¹"
            print(f"{r.id:>12}  " + "  ".join(f"{w:9.3f}" for w in r.omega_rad_s)
                  + f"   {r.nearest_rad_s:9.3f}        {rule}")
    if args.plot:
        plot_vehicle_frequencies(w0, table, args.plot)
        if not args.json:
            print(f"wrote {args.plot}")
    return 0


def _cmd_modes(args: argparse.Namespace) -> int:
    import bridge_modal
    from bridge_modal.studies import mode_pairs, plot_modes

    scenario = bridge_modal.load_scenario(args.scenario)
    pairs = mode_pairs(scenario, args.modes)
    print(f"{args.scenario}: bare bridge modes and their loaded counterparts "
          f"({len(pairs.loaded.vehicles_on_deck)} vehicle(s) on the deck)")
    print(f"\n{'mode':>4}  {'bare (rad/s)':>12}  {'loaded (rad/s)':>14}  {'shift %':>8}  "
          f"{'bridge share':>12}  {'shape score':>11}")
    for k, bm in enumerate(pairs.bare.modes):
        j = int(pairs.tracked.indices[k])
        if j < 0:
            print(f"{k + 1:>4}  {bm.omega_rad_s:12.4f}  {'—':>14}")
            continue
        lm = pairs.loaded.modes[j]
        print(f"{k + 1:>4}  {bm.omega_rad_s:12.4f}  {lm.omega_rad_s:14.4f}  "
              f"{(lm.omega_rad_s / bm.omega_rad_s - 1) * 100:8.3f}  "
              f"{lm.bridge_energy_fraction:12.3f}  {pairs.tracked.scores[k]:11.3f}")
    if args.plot:
        plot_modes(scenario, pairs, args.plot, title=args.scenario)
        print(f"\nwrote {args.plot}")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    import time

    import bridge_modal
    from bridge_modal.studies import plot_sweep, positions, sweep, write_sweep_csv

    scenario = bridge_modal.load_scenario(args.scenario)
    xs = positions(args.x0, args.x1, args.step)
    t0 = time.perf_counter()
    with _progress(len(xs) * len(set(args.vehicle)), "sweep") as bar:
        bar.unit = "position"
        points = sweep(scenario, args.vehicle, xs, jobs=args.jobs, progress=bar.update)
    elapsed = time.perf_counter() - t0
    print(f"{args.scenario}: {len(xs)} positions × {len(set(args.vehicle))} vehicle(s) in "
          f"{elapsed:.2f} s ({args.jobs} process(es))")
    print(f"\n{'vehicle':>12}  {'VIINF min %':>11} at x  {'VIINF max %':>11} at x   "
          f"{'ω¹ range (rad/s)':>22}")
    for vid in dict.fromkeys(args.vehicle):
        pts = [p for p in points if p.vehicle == vid]
        lo = min(pts, key=lambda p: p.viinf_percent)
        hi = max(pts, key=lambda p: p.viinf_percent)
        ws = [p.omega_rad_s for p in pts]
        print(f"{vid:>12}  {lo.viinf_percent:11.4f} {lo.x_m:6.2f}  {hi.viinf_percent:11.4f} "
              f"{hi.x_m:6.2f}   {min(ws):10.4f} – {max(ws):9.4f}")
    if args.csv:
        write_sweep_csv(points, args.csv)
        print(f"wrote {args.csv}")
    if args.plot:
        plot_sweep(scenario, points, args.plot, title=f"{args.scenario}: VIINF (Eq. 61)")
        print(f"wrote {args.plot}")
    return 0


def _cmd_recover(args: argparse.Namespace) -> int:
    from bridge_modal.io.bag import recover
    kept = recover(args.src, args.dst)
    print(f"{args.dst}: {kept} messages recovered from {args.src}")
    return 0


def _cmd_identify(args: argparse.Namespace) -> int:
    from bridge_modal.io.accelerations import load_accelerations, recorded_positions
    from bridge_modal.oma import identify_with_diagram
    acc, rate, channels = load_accelerations(args.file, args.rate)
    opts = {"f_min_hz": args.f_min, "max_order": args.max_order}
    if args.f_max is not None:
        opts["f_max_hz"] = args.f_max
    positions = args.positions
    if positions is None:
        positions = recorded_positions(args.file, channels)
    if positions is not None and len(positions) != acc.shape[1]:
        raise BridgeModalError(f"--positions: expected {acc.shape[1]} values (one per "
                               f"channel), got {len(positions)}")
    guide, bare = None, None
    if args.config or args.scenario:
        guide, bare = _guide(args, positions)
    modes, diagram = identify_with_diagram(acc, rate, guide=guide, **opts)
    if args.plot:
        from bridge_modal.oma.plot import plot_identification
        plot_identification(acc, rate, diagram, modes, args.plot, positions=positions,
                            title=f"{args.file}" + (" (model-guided)" if guide else ""))
    if args.json:
        print(json.dumps({"file": args.file, "sample_rate_hz": rate, "channels": channels,
                          "samples": int(acc.shape[0]), "positions_m": positions,
                          "model_guided": guide is not None,
                          "bare_hz": None if bare is None else list(bare),
                          "modes": [m.as_dict() for m in modes]}))
        return 0
    print(f"{args.file}: {acc.shape[0]} samples of {acc.shape[1]} channel(s) at {rate:g} Hz, "
          f"{len(modes)} mode(s)" + (", model-guided" if guide else ""))
    print(f"{'#':>3}  {'f (Hz)':>10}  {'std (Hz)':>9}  {'damping':>8}  {'MPC':>5}  "
          f"{'support':>7}  {'bare':>4}  {'MAC':>5}")
    for k, m in enumerate(modes, 1):
        std = "—" if math.isnan(m.frequency_std_hz) else f"{m.frequency_std_hz:.4f}"
        mac = "" if math.isnan(m.mac) else f"{m.mac:.3f}"
        print(f"{k:>3}  {m.frequency_hz:>10.4f}  {std:>9}  {m.damping_ratio:>8.4f}  "
              f"{m.mpc:>5.3f}  {m.support:>7.2f}  {m.bare_mode or '':>4}  {mac:>5}")
    reasons = sorted({m.frequency_std_reason for m in modes if m.frequency_std_reason})
    for r in reasons:
        print(f"std —: {r}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0


def _guide(args: argparse.Namespace, positions):
    """The bare model's guide of ``identify`` (--config or --scenario) and its frequencies."""
    from bridge_modal.monitoring.identifier import BareModel
    if args.config:
        from bridge_modal.workflows.node_config import load_monitor_settings
        st = load_monitor_settings(args.config)
        bridge, modes = st.bridge, args.modes or st.modes
    else:
        from bridge_modal.io.scenario import load_scenario
        bridge, modes = load_scenario(args.scenario).bridge, args.modes or 5
    if positions is None:
        raise BridgeModalError("--positions: needed with a model (where the channels stand, "
                               "m from the deck's left end)")
    deck = sum(bridge.spans)
    off = [x for x in positions if not 0.0 <= x <= deck]
    if off:
        raise BridgeModalError(f"--positions: {off[0]:g} m is off the deck (0…{deck:g} m)")
    model = BareModel(bridge, modes)
    return model.guide(positions), model.bare_hz


def _cmd_monitor(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from bridge_modal.workflows.node_config import (has_identifier_parameters,
                                             load_identifier_settings, load_monitor_settings)
    from bridge_modal.offline_monitor import (identifier_from_recording, monitor_recording,
                                              plot_run, plot_spans, write_spans_csv,
                                              write_windows_csv)
    from bridge_modal.replay import count_messages

    settings = load_monitor_settings(args.config)
    if args.baseline:
        if not Path(args.baseline).is_file():
            raise BridgeModalError(f"--baseline: no such file {args.baseline!r}")
        settings = settings.with_baseline_file(args.baseline)
    for b in args.bags:
        if not Path(b).is_file():
            raise BridgeModalError(f"bag: no such file {b!r}")
    if args.max_solve_rate is not None and not 0 <= args.max_solve_rate <= 1000:
        raise BridgeModalError(f"--max-solve-rate: must lie in 0…1000 Hz, got "
                               f"{args.max_solve_rate:g}")
    # The identifier's settings: its own config, or the sensors of a shared /** config.
    icfg = args.identifier_config
    if icfg is None and has_identifier_parameters(args.config):
        icfg = args.config
    if icfg:
        if args.positions is not None or args.window_s is not None:
            raise BridgeModalError(f"--positions/--window-s: {icfg} sets the identifier's "
                                   f"sensors and window")
        ident = load_identifier_settings(icfg)
    else:
        ident = identifier_from_recording(args.bags, settings, positions_m=args.positions,
                                          window_s=args.window_s)
    out = Path(args.out)
    files = [out / "windows.csv", out / "outputs.mcap", out / "monitor.png", out / "spans.csv",
             out / "spans.png"]
    there = [f for f in files if f.exists() or f.is_symlink()]
    if there and not args.overwrite:
        raise BridgeModalError(f"--out {args.out!r}: {there[0].name} exists; give --overwrite "
                               "to replace it, or choose another folder")
    out.mkdir(parents=True, exist_ok=True)
    for f in there:
        f.unlink()
    total = sum(count_messages(b) or 0 for b in args.bags) or None
    t0 = time.perf_counter()
    with _progress(total, "monitor") as bar:
        def stream(messages):
            for m in messages:
                bar.update(1)
                yield m
        run = monitor_recording(args.bags, settings, ident, outputs=files[1], progress=stream,
                                max_solve_rate_hz=args.max_solve_rate, history=args.history,
                                traffic_aware=not args.whole_windows)
    elapsed = time.perf_counter() - t0
    for bag in args.bags:
        _warn_damaged(bag, run.damaged, "judged")
    if not run.rows:
        raise BridgeModalError(f"monitor: no identification window completed (the recording "
                               f"is shorter than one {ident.window_s:g} s window; give "
                               f"--window-s)")
    write_windows_csv(run.rows, files[0])
    names = ", ".join(Path(b).name for b in args.bags)
    plot_run(run, files[2], title=f"{names} (bridge-modal monitor)")
    spans = run.spans
    _monitor_summary(run, ident, settings, elapsed)
    if spans:
        write_spans_csv(spans, files[3])
        plot_spans(spans, run.events, files[4], title=f"{names}: EI change per span "
                                                     f"(bridge-modal monitor)")
        e = spans[-1]
        print(f"where and how much (after {e.windows} window(s), against {run.spans_against}; "
              f"shapes: {run.spans_shapes}): {e.text}")
        if e.identifiability is not None and e.identifiability.indistinct:
            pairs = ", ".join(f"{i} and {j}" for i, j in e.identifiability.indistinct)
            what = "modes and shapes" if run.spans_shapes_weighed else "modes"
            print(f"these {what} cannot tell apart spans {pairs}")
    print("wrote " + ", ".join(str(f) for f in files if f.exists()))
    return 0


def _monitor_summary(run, ident, settings, elapsed: float) -> None:
    print(f"{run.messages} messages; {run.windows} window(s) of {ident.window_s:g} s "
          f"({ident.window_overlap:.0%} overlap) from {len(ident.sensors)} sensor(s) at "
          f"{ident.sample_rate_hz:g} Hz, model-guided by {settings.modes} bare mode(s); {elapsed:.1f} s")
    print(f"{'mode':>4}  {'bare (Hz)':>9}  {'found':>9}  {'OK':>4}  {'WARN':>4}  {'ERROR':>5}  "
          f"{'STALE':>5}  {'median error (%)':>16}")
    for k in sorted({r.mode for r in run.rows}):
        rs = [r for r in run.rows if r.mode == k]
        found = [r for r in rs if not math.isnan(r.identified_hz)]
        errs = sorted(r.error_percent for r in found if not math.isnan(r.error_percent))
        med = f"{errs[len(errs) // 2]:+.2f}" if errs else "—"
        n = {lv: sum(r.level == lv for r in rs) for lv in ("OK", "WARN", "ERROR", "STALE")}
        print(f"{k:>4}  {rs[0].bare_hz:>9.4f}  {len(found):>4} / {len(rs):<3}  {n['OK']:>4}  "
              f"{n['WARN']:>4}  {n['ERROR']:>5}  {n['STALE']:>5}  {med:>16}")
    c = run.level_counts()
    graded = c["OK"] + c["WARN"] + c["ERROR"]
    if graded:
        print(f"graded window-modes: {graded}; ERROR {c['ERROR']} ({c['ERROR'] / graded:.1%}), "
              f"WARN {c['WARN']} ({c['WARN'] / graded:.1%})")
    for ev in run.events:
        print(f"event at {ev.start_s:g} s: {ev.text}")
    for text in (run.failed + run.skipped + run.problems)[:5]:
        print(f"problem: {text}")
    for topic, n in run.skipped_topics.items():
        print(f"left out: {n} message(s) of the recording's own {topic}")
    if run.resumed:
        print(f"spans: continued from {run.resumed} window(s) of the history")


def _baseline_inputs(args: argparse.Namespace, baseline=None):
    """The windows of ``args.inputs`` within --from/--until, the monitor's settings (when
    --config is given) and how slot inputs were tracked (the ``tracking`` a baseline stores:
    None for tracked inputs). Slot inputs are tracked to --modes-near, else to ``baseline``'s
    stored references (a check tracks as its fit did), else to the modes found in the chosen
    time range."""
    import math
    from bridge_modal.workflows.windows_table import load_windows, parse_time
    settings = None
    if args.config:
        from bridge_modal.workflows.node_config import load_monitor_settings
        settings = load_monitor_settings(args.config)
    stored = baseline.tracking if baseline is not None else None
    refs = None
    if args.modes_near:
        try:
            refs = [float(x) for x in args.modes_near.split(",")]
        except ValueError:
            raise BridgeModalError(f"--modes-near: expected comma-separated Hz, got "
                                   f"{args.modes_near!r}") from None
        if not refs or any(not (r > 0 and math.isfinite(r)) for r in refs):
            raise BridgeModalError(f"--modes-near: expected positive Hz, got {args.modes_near!r}")
    elif stored is not None:
        refs = stored["references_hz"]
    band = args.match_band if args.match_band is not None else \
        stored["match_percent"] if stored is not None else 3.0
    min_mpc = args.min_mpc if args.min_mpc is not None else \
        stored["min_mpc"] if stored is not None else 0.0
    lo = parse_time(args.t_from, "--from") if args.t_from else -math.inf
    hi = parse_time(args.until, "--until") if args.until else math.inf
    table = load_windows(args.inputs, settings, temperature_path=args.temperature,
                         references_hz=refs, min_mpc=min_mpc, max_relative=band / 100.0,
                         reference_range_s=(lo, hi))
    tracking = {"references_hz": list(table.references_hz), "match_percent": band,
                "min_mpc": min_mpc} if table.references_hz else None
    return table.between(lo, hi), settings, tracking


def _health_settings(args, settings, modes: int, model: str = "temperature", factors: int = 1):
    from dataclasses import replace
    from bridge_modal.monitoring.health import HealthSettings
    base = settings.health if settings is not None else HealthSettings()
    return replace(base, model=model, factors=factors, false_alarm_days=args.false_alarm_days,
                   k=args.persistence[0], n=args.persistence[1], training_windows=0,
                   ewma_lambda=base.ewma_lambda if args.ewma_lambda is None else
                   args.ewma_lambda,
                   modes=max(modes, base.modes if settings is not None else modes)).check()


def _cmd_baseline(args: argparse.Namespace) -> int:
    from bridge_modal.workflows.baseline_file import load_baseline
    b = load_baseline(args.baseline) if args.action == "check" else None
    table, settings, tracking = _baseline_inputs(args, b)
    if table.t_s.size == 0:
        raise BridgeModalError("inputs: no window in the chosen time range")
    if table.references_hz and not getattr(args, "json", False):
        whence = " (the baseline's)" if b is not None and b.tracking and not args.modes_near \
            else ""
        print(f"tracked modes (Hz){whence}: " + ", ".join(f"{r:.4g}" for r in
                                                          table.references_hz)
              + f"; matched within {tracking['match_percent']:g} %")
    if args.action == "fit":
        return _baseline_fit(args, table, settings, tracking)
    return _baseline_check(args, b, table, settings)


def _baseline_fit(args: argparse.Namespace, table, settings, tracking) -> int:
    """``baseline fit``: fit, calibrate, write (or refuse), and say what was promised."""
    import math
    from pathlib import Path
    import numpy as np
    from bridge_modal.workflows.baseline_file import write_baseline
    from bridge_modal.monitoring.baseline import TrainingSet, fit_baseline
    from bridge_modal.monitoring.health import limits_for
    out = Path(args.out)
    if (out.exists() or out.is_symlink()) and not args.replace:
        raise BridgeModalError(f"--out {args.out!r}: exists; give --replace to rename it "
                               "aside and write a new one")
    hs = _health_settings(args, settings, len(table.modes), args.model, args.factors)
    b = fit_baseline(TrainingSet.of(table.t_s, table.frequency_hz, table.temperature_c,
                                    table.modes), args.model, factors=args.factors,
                     bridge=hs.bridge if settings is not None else None,
                     tracking=tracking)
    b, shapes_line = _with_shape_reference(b, table, settings)
    lim = limits_for(b, hs)
    cal = lim.calibration
    assert cal is not None                # limits_for always says how it calibrated
    promise = cal.promise(b.window_period_s)
    if args.refuse_unsupported and not cal.supported:
        raise BridgeModalError(f"--refuse-unsupported: {promise}; nothing written")
    write_baseline(out, b)
    if args.json:
        print(json.dumps({"out": str(out), "model": b.model, "windows": int(table.t_s.size),
                          "window_period_s": b.window_period_s,
                          "knot_c": b.knot_c if math.isfinite(b.knot_c) else None,
                          "modes": list(b.modes),
                          "t2_limit": lim.t2_limit(b.dof), "z_limit": lim.z_limit,
                          "promise": promise, **cal.to_dict(),
                          "shape_reference": None if b.shape_reference is None else
                          b.shape_reference.to_dict()}))
        return 0
    knot = f", freezing knot at {b.knot_c:g} °C" if math.isfinite(b.knot_c) else ""
    print(f"{table.source}: {table.t_s.size} windows, one every "
          f"{b.window_period_s / 3600:.3g} h; {b.model} model{knot}")
    head = f"{'mode':>4}  {'windows':>7}  {'out':>3}  {'mean (Hz)':>10}  {'std (mHz)':>9}"
    head += f"  {'residual (mHz)':>14}"
    if b.model == "temperature":
        head += f"  {'slope (mHz/°C)':>14}  {'(%/°C)':>7}  {'frost (mHz/°C)':>14}"
    print(head)
    for j, k in enumerate(b.modes):
        mean = float(np.nanmean(table.frequency_hz[:, j]))
        line = (f"{k:>4}  {b.windows[j]:>7}  {b.rejected[j]:>3}  {mean:>10.4f}  "
                f"{b.raw_std_hz[j] * 1e3:>9.2f}  {b.cv_rms_hz[j] * 1e3:>14.2f}")
        if b.model == "temperature":
            a, sl, fr = b.coefficients[j]
            line += (f"  {sl * 1e3:>14.3f}  {sl / mean * 100:>+7.3f}  "
                     f"{fr * 1e3 if math.isfinite(b.knot_c) else math.nan:>14.3f}")
        print(line)
    print(f"limits for one false alarm per {hs.false_alarm_days:g} days with {hs.k} of "
          f"{hs.n} persistence: T² ≤ {lim.t2_limit(b.dof):.3g} ({b.dof} dof), "
          f"|z| ≤ {lim.z_limit:.3g} per mode; calibrated on the training's "
          f"cross-validated residuals (lag-1 correlation {cal.lag1_correlation:.2f}): "
          + ", ".join(f"{c.alarm} {c.method} (×{c.kappa:.2f})" for c in cal.alarms))
    print(promise)
    if shapes_line:
        print(shapes_line)
    print(f"wrote {out}")
    return 0


def _with_shape_reference(b, table, settings):
    """The baseline with the healthy shape reference of the table's windows (window
    histories keep the identified shapes; ``monitoring.locator.fit_shape_reference``) and a
    line saying what it holds ("" when no input kept shapes)."""
    from dataclasses import replace
    import numpy as np
    from bridge_modal.core.model import Bridge
    from bridge_modal.monitoring.locator import SHAPE_REFERENCE_MIN_WINDOWS, fit_shape_reference
    if not any(x is not None for x in table.shapes):
        return b, ""
    if table.bridge is not None:
        bridge = Bridge(tuple(table.bridge["spans"]), tuple(table.bridge["flexural_rigidity"]),
                        tuple(table.bridge["mass_per_length"]))
    elif settings is not None:
        bridge = settings.bridge
    else:
        return b, "no shape reference: the bridge is not known (give --config)"
    modes = max(x.shape[1] for x in table.shapes if x is not None)
    ref = fit_shape_reference(bridge, modes, table.t_s, table.shapes, table.shape_positions_m,
                              b.window_period_s)
    if ref is None:
        return b, (f"no shape reference: fewer than {SHAPE_REFERENCE_MIN_WINDOWS} windows "
                   "kept shapes at the same sensors")
    ok = np.isfinite(ref.mean)
    return replace(b, shape_reference=ref), (
        f"shape reference: {max(ref.windows)} windows at sensors "
        f"{','.join(f'{x:g}' for x in ref.positions_m)} m, {int(ok.sum())} coordinates, "
        f"their median σ {float(np.median(ref.std[ok])) * 100:.3f} % (the span locator judges "
        "shapes against it)")


def _baseline_check(args: argparse.Namespace, b, table, settings) -> int:
    """``baseline check``: the windows assessed against baseline ``b``, summarised."""
    import math
    from pathlib import Path
    import numpy as np
    from bridge_modal.workflows.windows_table import parse_time
    from bridge_modal.monitoring.health import (assess_series, check_baseline, limits_for,
                                                summarise)
    cols = list(table.modes)
    if [k for k in b.modes if k not in cols]:
        raise BridgeModalError(f"{args.baseline}: baseline covers modes {list(b.modes)}; the "
                               f"inputs hold {cols}")
    hs = _health_settings(args, settings, max(cols), b.model, max(1, b.components.shape[1]))
    check_baseline(b, hs, f"baseline {args.baseline!r}")
    if b.needs_temperature and not np.isfinite(table.temperature_c).any():
        raise BridgeModalError(f"{args.baseline}: a temperature baseline needs the windows' "
                               "temperatures (--temperature FILE, or a temperature_c column); "
                               "the inputs have none")
    F = np.full((table.t_s.size, max(cols)), np.nan)
    for j, k in enumerate(cols):
        F[:, k - 1] = table.frequency_hz[:, j]
    interventions = [parse_time(x, "--intervention") for x in args.intervention]
    results = assess_series(b, hs, table.t_s, F, table.temperature_c, interventions)
    lim = limits_for(b, hs)
    cal = lim.calibration
    assert cal is not None                # limits_for always says how it calibrated
    summ = summarise(results, lim.rate_per_window)
    days = (table.t_s[-1] - table.t_s[0]) / 86400.0 if table.t_s.size > 1 else 0.0
    if args.csv:
        from bridge_modal.workflows.windows_table import write_table
        extra: dict[str, list] = {"level": [a.level for a in results],
                                  "t2": [a.t2 for a in results],
                 "t2_limit": [a.t2_limit for a in results]}
        for k in b.modes:
            extra[f"z_{k}"] = [a.z[k - 1] for a in results]
        write_table(args.csv, table, extra)
    if args.chart:
        from bridge_modal.report import plot_control_chart
        plot_control_chart(results, b, args.chart, title=f"{table.source} against "
                                                         f"{Path(args.baseline).name}")
    doc = {"windows": summ.windows, "assessed": summ.assessed, "exceeded": summ.exceeded,
           "alarm_windows": summ.alarm_windows, "alarm_episodes": summ.episodes,
           "first_alarm_s": None if math.isnan(summ.first_alarm_s) else summ.first_alarm_s,
           "rate_per_window": summ.rate_per_window,
           "stated_rate_per_window": summ.stated_rate_per_window, "days": days,
           "lost_windows": summ.lost_windows, "lost_modes": list(summ.lost_modes),
           "supported_rate_per_window": cal.to_dict()["supported_rate_per_window"],
           "rate_interval_per_window": cal.to_dict()["rate_interval_per_window"],
           "promise": cal.promise(b.window_period_s), "interventions_s": interventions}
    if args.json:
        print(json.dumps(doc))
        return 0
    print(f"{table.source}: {summ.windows} windows over {days:.1f} days, {summ.assessed} "
          f"assessed against {args.baseline} ({b.model} model)")
    print(f"beyond a limit: {summ.exceeded} windows; in alarm ({hs.k} of {hs.n}): "
          f"{summ.alarm_windows} windows in {summ.episodes} episode(s)")
    print(f"alarm rate per window: {summ.rate_per_window:.4f} (stated "
          f"{summ.stated_rate_per_window:.4f}, one per {hs.false_alarm_days:g} days)")
    print(cal.promise(b.window_period_s))
    if summ.lost_modes:
        first_lost = next(a for a in results if a.lost)
        print(f"modes lost (not identified while the others were, for longer than a healthy "
              f"bridge misses them): {', '.join(map(str, summ.lost_modes))} — in "
              f"{summ.lost_windows} windows, first at {first_lost.end_s:.0f} s")
    if args.chart:
        print(f"wrote {args.chart}")
    if args.csv:
        print(f"wrote {args.csv}")
    return 0


def _cmd_history(args: argparse.Namespace) -> int:
    import math
    import numpy as np
    from bridge_modal.io.history import read_history
    h = read_history(args.file)
    n = h.end_s.size
    levels = {lv: h.level.count(lv) for lv in ("OK", "WARN", "ERROR", "STALE") if lv in h.level}
    found = np.sum(np.isfinite(h.frequency_hz), axis=0)
    median = [float(np.nanmedian(h.frequency_hz[:, k])) if found[k] else math.nan
              for k in range(h.frequency_hz.shape[1])]
    last: dict[str, Any] = {}
    if h.span_change_percent.size:
        ok = np.flatnonzero(np.isfinite(h.span_change_percent).any(axis=1))
        if ok.size:
            i = int(ok[-1])
            last = {"window_end_s": float(h.end_s[i]),
                    "ei_change_percent": [None if not math.isfinite(v) else float(v)
                                          for v in h.span_change_percent[i]],
                    "std_percent": [None if not math.isfinite(v) else float(v)
                                    for v in h.span_std_percent[i]]}
    if args.csv:
        import csv
        from pathlib import Path
        Path(args.csv).parent.mkdir(parents=True, exist_ok=True)
        with open(args.csv, "w" if args.overwrite else "x", newline="") as fh:
            w = csv.writer(fh)
            m, s = h.frequency_hz.shape[1], h.span_change_percent.shape[1]
            w.writerow(["window_start_s", "window_end_s", "temperature_c", "level"]
                       + [f"compensated_hz_{k + 1}" for k in range(m)]
                       + [f"z_{k + 1}" for k in range(m)]
                       + [f"ei_change_percent_{j}" for j in range(s)]
                       + [f"std_percent_{j}" for j in range(s)])
            cell = lambda v: "" if not math.isfinite(v) else f"{v:.10g}"  # noqa: E731
            for i in range(n):
                w.writerow([f"{h.start_s[i]:.9f}", f"{h.end_s[i]:.9f}", cell(h.temperature_c[i]),
                            h.level[i]] + [cell(v) for v in h.frequency_hz[i]]
                           + [cell(v) for v in h.z[i]]
                           + [cell(v) for v in h.span_change_percent[i]]
                           + [cell(v) for v in h.span_std_percent[i]])
    if args.png:
        from bridge_modal.report import plot_history
        plot_history(h, args.png, title=args.file)
    doc = {"windows": n, "first_end_s": float(h.end_s[0]) if n else None,
           "last_end_s": float(h.end_s[-1]) if n else None, "levels": levels,
           "modes_found": [int(x) for x in found],
           "median_compensated_hz": [None if not math.isfinite(v) else v for v in median],
           "last_span_estimate": last, "bridge": h.bridge}
    if args.json:
        print(json.dumps(doc))
        return 0
    days = (h.end_s[-1] - h.end_s[0]) / 86400.0 if n > 1 else 0.0
    print(f"{args.file}: {n} windows over {days:.2f} days; levels: "
          + ", ".join(f"{k} {v}" for k, v in levels.items()))
    for k, (c, f) in enumerate(zip(found, median), 1):
        print(f"  mode {k}: found in {c} windows, median compensated "
              + ("—" if not math.isfinite(f) else f"{f:.4f} Hz"))
    if last:
        print("  latest span estimate: " + ", ".join(
            f"span {j}: " + ("—" if c is None else f"{c:+.2f} ± {sd:.2f} %")
            for j, (c, sd) in enumerate(zip(last["ei_change_percent"], last["std_percent"]))))
    for name in ("csv", "png"):
        if getattr(args, name):
            print(f"wrote {getattr(args, name)}")
    return 0


def _cmd_call(args: argparse.Namespace) -> int:
    from bridge_modal.ros.call import call_trigger
    ok, message = call_trigger(args.service, args.timeout)
    print(f"{'success' if ok else 'failed'}: {message}")
    return 0 if ok else 1


def _cmd_lifecycle(args: argparse.Namespace) -> int:
    from bridge_modal.ros.call import lifecycle
    ok, state = lifecycle(args.node, args.transition, args.timeout)
    print(f"{'' if ok else 'transition refused; '}state: {state}")
    return 0 if ok else 1


def _cmd_stack(args: argparse.Namespace) -> int:
    from pathlib import Path
    from bridge_modal.ros.stack import plan, run
    if args.record and (Path(args.record).exists() or Path(args.record).is_symlink()):
        raise BridgeModalError(f"--record {args.record!r}: exists; not overwritten")
    members = plan(args.configs, args.namespace, args.record)
    return run(members)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from bridge_modal.simulation import simulate_to_folder
    summary = simulate_to_folder(args.run, args.out, plot=args.plot, overwrite=args.overwrite,
                                 show_progress=not args.json)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"wrote {summary['bag']} ({summary['messages']} messages, {summary['samples']} "
              f"samples per sensor, time step {summary['time_step_s'] * 1e3:.3g} ms)")
        if summary["png"]:
            print(f"wrote {summary['png']}")
    return 0


#: Commands that guard their own outputs (monitor, simulate: --overwrite of their folder;
#: baseline fit: --replace renames aside).
_OWN_OUTPUTS = ("monitor", "simulate", "recover", "stack")


def _output_files(args: argparse.Namespace) -> list:
    """The files a command was asked to write (--csv, --png, --plot, --chart; replay's
    folder), so that an existing one is refused before any work is done."""
    from pathlib import Path
    if args.command in _OWN_OUTPUTS or getattr(args, "action", None) == "fit":
        return []
    out = [Path(v) for name in ("csv", "png", "chart", "plot")
           if isinstance(v := getattr(args, name, None), str)]
    if args.command == "replay" and not args.publish:
        folder = Path(args.out) if args.out else Path("out") / Path(args.bag).stem
        out += [folder / n for n in ("predictions.csv", "outputs.mcap", "plot.png")]
    return out


def _guard_outputs(args: argparse.Namespace) -> None:
    """Refuse to write over a file unless --overwrite (then it is removed first: the user
    asked for it)."""
    from pathlib import Path
    for name in ("bag", "scenario", "run", "src"):
        v = getattr(args, name, None)
        if isinstance(v, str) and not Path(v).exists():
            return            # the command names its missing input first, in its own words
    there = [f for f in _output_files(args) if f.exists() or f.is_symlink()]
    if not there:
        return
    if not getattr(args, "overwrite", False):
        raise BridgeModalError(f"{str(there[0])!r}: exists; not overwritten (give --overwrite "
                               "to replace it, or choose another name)")
    for f in there:
        if f.is_dir():
            raise BridgeModalError(f"{str(f)!r}: is a folder; not replaced")
        f.unlink()


def _stop_on_signals() -> list[int]:
    """SIGTERM and SIGHUP stop a command as Ctrl-C does (a KeyboardInterrupt, so every
    ``finally`` runs) instead of killing it mid-write; the signals received, for the exit
    status. ``replay --publish`` and ``stack`` put their own handlers in place of these."""
    received: list[int] = []

    def stop(signum, _frame):
        received.append(signum)
        raise KeyboardInterrupt
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, stop)
    return received


def _say_unusual_values() -> None:
    """Values the solver handles but road vehicles do not have: one warning line each."""
    import warnings
    from bridge_modal.io.plausible import UnusualValue
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, UnusualValue):
            sys.stderr.write(f"bridge-modal: warning: {message}\n")
        else:
            shown(message, category, filename, lineno, file, line)
    warnings.showwarning = show


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bridge-modal``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    _say_unusual_values()
    received = _stop_on_signals()
    try:
        _guard_outputs(args)
        return {"solve": _cmd_solve, "replay": _cmd_replay, "report": _cmd_report,
                "recover": _cmd_recover, "vehicle-frequencies": _cmd_vehicle_frequencies,
                "modes": _cmd_modes, "sweep": _cmd_sweep,
                "simulate": _cmd_simulate, "identify": _cmd_identify,
                "monitor": _cmd_monitor, "stack": _cmd_stack, "call": _cmd_call,
                "lifecycle": _cmd_lifecycle, "history": _cmd_history,
                "baseline": _cmd_baseline}[args.command](args)
    except BridgeModalError as exc:
        sys.stderr.write(f"bridge-modal: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        # Cut short by a signal: the commands' own cleanup has run (a bag being written gets
        # its footer, temporary files are removed). Not 0: a batch job stopped half way must
        # not look done to the script that ran it.
        signum = received[-1] if received else signal.SIGINT
        sys.stderr.write(f"bridge-modal: stopped by {signal.Signals(signum).name}\n")
        return 128 + int(signum)
    except BrokenPipeError:
        # The reader went away (`… --json | head`): end quietly, as a shell tool does. stdout
        # is pointed at /dev/null so that the interpreter's own flush at exit stays silent.
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    raise SystemExit(main())
