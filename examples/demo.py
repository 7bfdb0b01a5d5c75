"""``make demo``: the real node on bag 3 (mixed traffic, a bridge losing stiffness).

1. starts ``modal_monitor`` with ``config/three_span_paper.yaml``, recording to out/demo.mcap;
2. plays ``bags/3_mixed_three_span_damaged.mcap`` into it over DDS (``bridge-modal replay
   --publish``, at ``--rate`` times real time);
3. stops the node with SIGINT (it closes the recording);
4. prints predicted vs measured vs traffic-compensated frequencies at a few instants and the
   status levels reached, from the recorded /diagnostics, and writes out/demo.png.

Run from the repository root: ``.venv/bin/python examples/demo.py [--rate 6]``.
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--rate", type=float, default=6.0, help="playback speed-up")
    parser.add_argument("--bag", default=str(ROOT / "bags" / "3_mixed_three_span_damaged.mcap"))
    parser.add_argument("--config", default=str(ROOT / "config" / "three_span_paper.yaml"))
    parser.add_argument("--out", default=str(ROOT / "out"))
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    record = out / "demo.mcap"
    record.unlink(missing_ok=True)
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(random.randint(100, 160)))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("ROS_LOG_DIR", str(out / "ros_log"))
    print(f"demo: node on ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, recording to {record}",
          flush=True)
    # Played at `rate` times real time the layouts come `rate` times faster: let the node
    # solve as fast as it can, or it would judge measurements against layouts solved later.
    node = subprocess.Popen([str(BIN / "modal_monitor"), "--ros-args", "--params-file",
                             args.config, "-p", f"record_path:={record}",
                             "-p", f"max_solve_rate_hz:={max(20.0, 20.0 * args.rate)}"],
                            cwd=ROOT, env=env, stdin=subprocess.DEVNULL)
    t0 = time.monotonic()
    try:
        play = subprocess.run([str(BIN / "bridge-modal"), "replay", args.bag, "--publish",
                               "--rate", str(args.rate), "--wait-subscribers", "30"],
                              cwd=ROOT, env=env, stdin=subprocess.DEVNULL)
        if play.returncode != 0:
            print("demo: playing the bag failed", file=sys.stderr)
            return 1
        time.sleep(1.5)                       # the last layouts are solved and recorded
    finally:
        if node.poll() is None:
            node.send_signal(signal.SIGINT)
        try:
            node.wait(timeout=20)
        except subprocess.TimeoutExpired:
            node.kill()
            node.wait()
    if node.returncode != 0:
        print(f"demo: the node exited with {node.returncode}", file=sys.stderr)
        return 1
    print(f"demo: played {Path(args.bag).name} at {args.rate:g}× in "
          f"{time.monotonic() - t0:.0f} s\n", flush=True)
    report = subprocess.run([str(BIN / "bridge-modal"), "report", str(record), "--config",
                             args.config, "--png", str(out / "demo.png")], cwd=ROOT, env=env)
    return report.returncode


if __name__ == "__main__":
    raise SystemExit(main())
