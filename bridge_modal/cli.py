"""The ``bridge-modal`` command.

``bridge-modal solve SCENARIO [--modes N | --max-frequency-hz F] [--method exact|fe] [--json]``
``bridge-modal replay BAG --config CONFIG [--out DIR]`` (offline, no DDS)
``bridge-modal replay BAG --publish [--rate R] [--loop] [--clock] [--topic T ...]``
``bridge-modal report BAG [--config CONFIG] [--png FILE] [--csv FILE]`` (a recorded node run)
``bridge-modal recover IN.mcap OUT.mcap``

Errors in the input print one line, ``bridge-modal: error: …`` naming the field and the value,
and exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Sequence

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


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``bridge-modal``."""
    parser = _Parser(prog="bridge-modal",
                     description="Natural frequencies of a continuous bridge under vehicles.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    p = sub.add_parser("solve", help="natural frequencies and modes of a scenario file")
    p.add_argument("scenario", help="scenario file (.yaml, .yml or .json)")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--modes", type=_positive_int, help="number of lowest modes (default 10)")
    group.add_argument("--max-frequency-hz", type=_positive_float,
                       help="every mode below this frequency (Hz)")
    p.add_argument("--method", choices=("exact", "fe"), default="exact",
                   help="exact dynamic stiffness (default) or finite elements")
    p.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser("replay", help="replay a traffic bag: offline through the monitor, or "
                                      "onto the ROS graph with --publish")
    p.add_argument("bag", help="MCAP bag (rosbag2 layout)")
    p.add_argument("--config", help="node config file (--params-file YAML), offline replay")
    p.add_argument("--out", help="output folder of an offline replay (default out/<bag name>)")
    p.add_argument("--publish", action="store_true",
                   help="publish the bag onto the ROS graph with its original timing")
    p.add_argument("--rate", type=_positive_float, default=1.0, help="time scale (--publish)")
    p.add_argument("--loop", action="store_true", help="start over at the end (--publish)")
    p.add_argument("--clock", action="store_true", help="also publish /clock (--publish)")
    p.add_argument("--topic", action="append", help="only this topic (repeatable; --publish)")
    p.add_argument("--wait-subscribers", type=_positive_float, metavar="SECONDS",
                   help="first wait until every topic has a subscriber (--publish)")

    p = sub.add_parser("report", help="table and plot of a recorded node run (/diagnostics)")
    p.add_argument("bag", help="MCAP file recorded by the node (record_path)")
    p.add_argument("--config", help="node config file, for the warn/error levels in the plot")
    p.add_argument("--png", help="write the plot here")
    p.add_argument("--csv", help="write the rows here")

    p = sub.add_parser("recover", help="make a valid MCAP of a truncated one")
    p.add_argument("src", help="truncated MCAP file")
    p.add_argument("dst", help="recovered file to write")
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

    from bridge_modal.io.node_config import load_monitor_settings
    from bridge_modal.replay import count_messages, replay
    from bridge_modal.report import plot, summary_table, write_csv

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
    if not result.rows:
        raise BridgeModalError(f"replay: {args.bag!r}: no layout could be solved"
                               + (f" ({result.problems[0]})" if result.problems else ""))
    write_csv(result.rows, out / "predictions.csv")
    plot(result.rows, out / "plot.png", warn_percent=settings.warn,
         error_percent=settings.error, title=f"{Path(args.bag).name} (offline replay)")
    print(summary_table(result.rows))
    print(f"\n{result.messages} messages, {len(result.predictions)} layouts solved in "
          f"{elapsed:.1f} s; {len(result.problems)} input problem(s)")
    for text in result.problems[:5]:
        print(f"problem: {text}")
    print(f"wrote {out / 'predictions.csv'}, {out / 'outputs.mcap'}, {out / 'plot.png'}")
    return 0


def _replay_publish(args: argparse.Namespace) -> int:
    import rclpy

    from bridge_modal.ros.player import Player
    rclpy.init(args=None)
    node = rclpy.create_node("bridge_modal_player")
    try:
        player = Player(node, args.bag, topics=args.topic, clock=args.clock)
        if args.wait_subscribers and not player.wait_for_subscribers(args.wait_subscribers):
            sys.stderr.write("bridge-modal: warning: not every topic has a subscriber; "
                             "playing anyway\n")
        with _progress(None if args.loop else len(player.messages), "publish") as bar:
            sent = player.play(rate=args.rate, loop=args.loop, on_progress=bar.update)
        print(f"published {sent} messages from {args.bag}")
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from bridge_modal.monitoring import DEFAULTS
    from bridge_modal.report import plot, rows_from_bag, summary_table, write_csv

    warn, error = DEFAULTS["warn_deviation_percent"], DEFAULTS["error_deviation_percent"]
    if args.config:
        from bridge_modal.io.node_config import load_monitor_settings
        settings = load_monitor_settings(args.config)
        warn, error = settings.warn, settings.error
    rows = rows_from_bag(args.bag)
    print(summary_table(rows))
    if args.csv:
        write_csv(rows, args.csv)
        print(f"wrote {args.csv}")
    if args.png:
        plot(rows, args.png, warn_percent=warn, error_percent=error,
             title=f"{args.bag} (recorded node outputs)")
        print(f"wrote {args.png}")
    return 0


def _cmd_recover(args: argparse.Namespace) -> int:
    from bridge_modal.io.bag import recover
    kept = recover(args.src, args.dst)
    print(f"{args.dst}: {kept} messages recovered from {args.src}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bridge-modal``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return {"solve": _cmd_solve, "replay": _cmd_replay, "report": _cmd_report,
                "recover": _cmd_recover}[args.command](args)
    except BridgeModalError as exc:
        sys.stderr.write(f"bridge-modal: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
