"""``bridge-modal stack``: the identifier and the monitor started as one supervised group — what
``launch/monitor.launch.py`` does for a full ROS install, without ``launch`` (not on PyPI).

* Each node runs as its own process, started from this Python (``python -c`` of its entry
  point), with ``--ros-args``, the params files that hold its parameters, the namespace
  (``-r __ns:=/NS``) and, for the monitor, ``record_path``.
* SIGINT, SIGTERM and SIGHUP are forwarded to every child (as SIGINT); the children stop
  cleanly (the recording closed with its footer) and the stack exits 0 when they all did.
* A child that dies on its own is reported in one line (its name and exit status); the others
  are then stopped the same clean way and the stack exits 1.
* A child that does not stop within ``STOP_TIMEOUT_S`` after the signal is killed, and said.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from bridge_modal.errors import BridgeModalError

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
#: How long a child may take to stop after the stack forwarded a signal (s).
STOP_TIMEOUT_S = 15.0
#: How often the supervisor looks at its children (s).
POLL_S = 0.1

ENTRY = {"modal_identifier": "bridge_modal.ros.identifier",
         "modal_monitor": "bridge_modal.ros.node"}


@dataclass(frozen=True)
class Member:
    """One process of the stack: its name and command line."""

    name: str
    argv: tuple[str, ...]


def plan(configs: Sequence[str], namespace: str = "", record: str = "") -> list[Member]:
    """The processes for ``configs`` (params files): the identifier when a file holds its
    parameters, the monitor always (it needs a file with its bridge). BridgeModalError when
    a file is missing or no file holds the monitor's parameters."""
    from bridge_modal.workflows.node_config import (has_identifier_parameters,
                                                    has_monitor_parameters)
    if not configs:
        raise BridgeModalError("stack: give at least one params file")
    for c in configs:
        if not Path(c).is_file():
            raise BridgeModalError(f"stack: no such file {c!r}")
    if namespace and not all(part.replace("_", "a").isalnum() and not part[0].isdigit()
                             for part in namespace.strip("/").split("/") if part):
        raise BridgeModalError(f"--namespace: expected names of letters, digits and _, got "
                               f"{namespace!r}")
    ident = [c for c in configs if has_identifier_parameters(c)]
    monitor = [c for c in configs if has_monitor_parameters(c)]
    if not monitor:
        raise BridgeModalError("stack: no params file holds the monitor's parameters (a "
                               "bridge_modal_monitor section, or /** with its bridge)")
    tail = ["-r", f"__ns:=/{namespace.strip('/')}"] if namespace.strip("/") else []
    out = []
    for name, files in (("modal_identifier", ident), ("modal_monitor", monitor)):
        if not files:
            continue
        argv = [sys.executable, "-c", f"import sys; from {ENTRY[name]} import main; "
                                      "sys.exit(main())", "--ros-args"]
        for f in files:
            argv += ["--params-file", str(Path(f).resolve())]
        if name == "modal_monitor" and record:
            argv += ["-p", f"record_path:={Path(record).resolve()}"]
        out.append(Member(name, tuple(argv + tail)))
    return out


def run(members: Sequence[Member], *, out=sys.stderr) -> int:
    """Start ``members`` and supervise them (see the module doc); the exit status."""
    stopping: list[int] = []
    previous = {s: signal.signal(s, lambda signum, _f: stopping.append(signum))
                for s in STOP_SIGNALS}
    procs: list[tuple[Member, subprocess.Popen]] = []
    status = 0
    try:
        for m in members:
            procs.append((m, subprocess.Popen(list(m.argv), stdin=subprocess.DEVNULL)))
            out.write(f"bridge-modal stack: started {m.name} (pid {procs[-1][1].pid})\n")
        out.flush()
        while not stopping:
            dead = [(m, p) for m, p in procs if p.poll() is not None]
            if dead:
                for m, p in dead:
                    out.write(f"bridge-modal stack: {m.name} exited with status "
                              f"{p.returncode}; stopping the others\n")
                status = 1
                break
            time.sleep(POLL_S)
    finally:
        for _m, p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + STOP_TIMEOUT_S
        for m, p in procs:
            try:
                code = p.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                code = p.wait()
                out.write(f"bridge-modal stack: {m.name} did not stop within "
                          f"{STOP_TIMEOUT_S:g} s; killed\n")
                status = 1
            if stopping and code != 0:
                out.write(f"bridge-modal stack: {m.name} stopped with status {code}\n")
                status = 1
        for s, h in previous.items():
            signal.signal(s, h)
        out.flush()
    return status
