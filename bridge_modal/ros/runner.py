"""How the project's nodes run as programs: init, spin, stop cleanly on a signal.

SIGINT, SIGTERM and SIGHUP all stop a node the same way: the executor is woken by the
context's shutdown, the node is destroyed (its recorder closed, so a recording keeps its
footer), and the program exits 0. Python's own SIGINT handler raises KeyboardInterrupt wherever
the main thread happens to be — inside rclpy's C++ bindings that surfaces as an unrelated
RuntimeError with a traceback — so it is replaced by a handler that only asks for shutdown.
"""

from __future__ import annotations

import os
import signal
import sys
from typing import Callable, Sequence

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from bridge_modal.errors import BridgeModalError

RCLError = _rclpy.RCLError

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: The longest a stop signal waits to be seen (s).
SIGNAL_LATENCY_S = 0.25


def usage(name: str, doc: str, parameters: Sequence[tuple]) -> str:
    """The ``--help`` text of a node: its summary, how to run it, its parameters."""
    summary = " ".join(doc.strip().split("\n\n")[0].split())
    lines = [summary, "",
             f"usage: {name} [--ros-args --params-file FILE -p NAME:=VALUE -r __ns:=/NS ...]",
             "", "parameters:"]
    for entry in parameters:
        lines.append(f"  {entry[0]:<28} {entry[-1]}")
    return "\n".join(lines) + "\n"


def warn_undeclared(node) -> list[str]:
    """Log one warning per parameter given to ``node`` (params file, -p) that it does not
    declare — a misspelt name would otherwise be ignored silently; returns the names."""
    declared = set(node._parameters)          # rclpy keeps them here; no public accessor
    extra = sorted(n for n in node._parameter_overrides if n not in declared
                   and n != "use_sim_time")
    for n in extra:
        node.get_logger().warning(f"parameter {n!r} is not one of this node's; ignored "
                                  f"(misspelt?)")
    return extra


def run_node(name: str, make_node: Callable[[], Node], argv: Sequence[str] | None = None,
             help_text: str = "") -> int:
    """Run the node ``make_node()`` until a stop signal; 0 then, 1 with one line on stderr
    when the node refuses its parameters (``BridgeModalError`` or ``ParameterException``).
    ``-h``/``--help`` before any ``--ros-args`` prints ``help_text`` and starts nothing."""
    args = list(sys.argv if argv is None else argv)
    own = args[1:args.index("--ros-args")] if "--ros-args" in args else args[1:]
    if "-h" in own or "--help" in own:
        sys.stdout.write(help_text or f"{name}: a bridge_modal node\n")
        return 0
    for i, a in enumerate(args[:-1]):
        if a == "--params-file" and not os.path.isfile(args[i + 1]):
            sys.stderr.write(f"{name}: error: --params-file: no such file {args[i + 1]!r}\n")
            return 1
    stopped: list[int] = []

    def stop(signum, _frame) -> None:
        # Only the flag: the spin loop below looks at it every SIGNAL_LATENCY_S. Shutting the
        # context down here raced a node still being built (a signal during start-up then
        # ended in a traceback from inside rclpy); the finally below shuts it down.
        stopped.append(signum)

    previous = {s: signal.signal(s, stop) for s in STOP_SIGNALS}
    node: Node | None = None
    try:
        try:
            rclpy.init(args=args,
                       signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        except RCLError as exc:
            # rcl's own message names the file and what is wrong with it; keep its first part.
            text = str(exc).split(", at /")[0]
            sys.stderr.write(f"{name}: error: {text}\n")
            return 1
        if stopped:
            return 0
        try:
            node = make_node()
        except (BridgeModalError, ParameterException) as exc:
            sys.stderr.write(f"{name}: error: {exc}\n")
            return 1
        if stopped:
            return 0                # stopped while starting: the node is destroyed below
        warn_undeclared(node)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            # Python runs a signal handler only between bytecodes, never while rcl_wait blocks
            # in C: a node with nothing to wake it (an unconfigured managed node has no timer)
            # would never see SIGTERM. Waiting in slices lets the handler run.
            while not stopped and executor.context.ok():
                executor.spin_once(timeout_sec=SIGNAL_LATENCY_S)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except RuntimeError:
            if not stopped:         # a real failure, not a signal landing inside rclpy
                raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, h in previous.items():
            signal.signal(s, h)
    return 0
