"""The ``bridge-modal`` command.

``bridge-modal solve SCENARIO [--modes N | --max-frequency-hz F] [--method exact|fe] [--json]``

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


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bridge-modal``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return {"solve": _cmd_solve}[args.command](args)
    except BridgeModalError as exc:
        sys.stderr.write(f"bridge-modal: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
