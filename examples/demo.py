"""``make demo``: the whole loop over DDS, on a bag the twin recorded of a bridge losing
stiffness.

1. starts ``modal_identifier`` (``config/twin_identifier.yaml``: four accelerometers, windows of
   two minutes) and ``modal_monitor`` (``config/three_span_paper.yaml``, recording everything
   it sees and says to out/demo.mcap);
2. plays ``bags/5_twin_damaged_three_span.mcap`` (eight minutes of traffic; the middle span
   loses 4 % of its EI between 120 s and 180 s) into them over DDS at ``--rate`` times real
   time: accelerations into the identifier, traffic into the monitor;
3. the identifier turns each window of accelerations into measured frequencies; the monitor
   compares them with its prediction averaged over the same window;
4. stops both with SIGINT, prints the comparison and the levels reached from the recorded
   /diagnostics and writes out/demo.png.

Run from the repository root: ``.venv/bin/python examples/demo.py [--rate 8]``.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
TOPICS = ["/sensors/a1/imu", "/sensors/a2/imu", "/sensors/a3/imu", "/sensors/a4/imu",
          "/traffic/vehicle_positions", "/traffic/vehicle_parameters"]


def stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rate", type=float, default=8.0, help="playback speed-up")
    parser.add_argument("--bag", default=str(ROOT / "bags" / "5_twin_damaged_three_span.mcap"))
    parser.add_argument("--config", default=str(ROOT / "config" / "three_span_paper.yaml"))
    parser.add_argument("--identifier-config",
                        default=str(ROOT / "config" / "twin_identifier.yaml"))
    parser.add_argument("--out", default=str(ROOT / "out"))
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    record = out / "demo.mcap"
    record.unlink(missing_ok=True)            # the demo's own output of an earlier run
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(100, 160)))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_LOG_DIR", str(out / "ros_log"))
    print(f"demo: nodes on ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, recording to {record}",
          flush=True)
    identifier = subprocess.Popen([str(BIN / "modal_identifier"), "--ros-args",
                                   "--params-file", args.identifier_config],
                                  cwd=ROOT, env=env, stdin=subprocess.DEVNULL)
    # Played faster than real time, the layouts come faster too: let the monitor solve them.
    monitor = subprocess.Popen([str(BIN / "modal_monitor"), "--ros-args", "--params-file",
                                args.config, "-p", f"record_path:={record}",
                                "-p", f"max_solve_rate_hz:={max(20.0, 10.0 * args.rate)}",
                                "-p", f"measurement_timeout_s:={600.0 / args.rate}"],
                               cwd=ROOT, env=env, stdin=subprocess.DEVNULL)
    t0 = time.monotonic()
    try:
        topics = [a for t in TOPICS for a in ("--topic", t)]
        play = subprocess.run([str(BIN / "bridge-modal"), "replay", args.bag, "--publish",
                               "--rate", str(args.rate), "--wait-subscribers", "30", *topics],
                              cwd=ROOT, env=env, stdin=subprocess.DEVNULL)
        if play.returncode != 0:
            print("demo: playing the bag failed", file=sys.stderr)
            return 1
        time.sleep(3.0)                       # the last window is identified and compared
    finally:
        codes = (stop(identifier), stop(monitor))
    if codes != (0, 0):
        print(f"demo: the nodes exited with {codes}", file=sys.stderr)
        return 1
    print(f"demo: played {Path(args.bag).name} at {args.rate:g}× in "
          f"{time.monotonic() - t0:.0f} s\n", flush=True)
    report = subprocess.run([str(BIN / "bridge-modal"), "report", str(record), "--config",
                             args.config, "--png", str(out / "demo.png"), "--overwrite"],
                            cwd=ROOT, env=env)           # demo.png: the demo's own output
    return report.returncode


if __name__ == "__main__":
    raise SystemExit(main())
