"""Node benchmark: publish-to-prediction latency, CPU share and memory of ``modal_monitor``
running as its own process, fed 50 layouts/s of 30 vehicles moving over the three-span bridge
(the issue's benchmark) and, with ``--measured-rate``, measured frequencies as from an OMA
pipeline.

    .venv/bin/python bench/node_bench.py [--duration 60] [--rate 50] [--vehicles 30]
                                         [--measured-rate 0] [--max-solve-rate HZ]

Latency is measured from the layout's header stamp (wall clock of this process at publish) to
the arrival of the node's /diagnostics message naming that layout (`layout_stamp_s`, published
right after the prediction); layouts that the node coalesced away have no prediction and no
latency. CPU is the node process's user + system time over the run, as a share of one core;
memory is its resident set size after the warm-up, once a minute and at the end.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
os.environ.setdefault("ROS_LOG_DIR", str(ROOT / "out" / "ros_log"))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(os.getpid() % 90 + 5))

import rclpy  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

sys.path.insert(0, str(ROOT / "bench"))
from layouts import MIX, node_traffic  # noqa: E402

from bridge_modal.core.model import Scenario  # noqa: E402
from bridge_modal.workflows.node_config import load_monitor_settings  # noqa: E402
from bridge_modal.solver import solve  # noqa: E402


def proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def proc_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds of traffic")
    ap.add_argument("--rate", type=float, default=50.0, help="layouts per second")
    ap.add_argument("--vehicles", type=int, default=30)
    ap.add_argument("--measured-rate", type=float, default=0.0,
                    help="measured-frequency messages per second, as from an OMA pipeline "
                         "(0: none)")
    ap.add_argument("--max-solve-rate", type=float, default=None,
                    help="override the config's max_solve_rate_hz (default: keep the config's)")
    args = ap.parse_args()

    exe = Path(sys.executable).parent / "modal_monitor"
    cmd = [str(exe), "--ros-args", "--params-file", str(ROOT / "config" / "three_span_paper.yaml")]
    if args.max_solve_rate is not None:
        cmd += ["-p", f"max_solve_rate_hz:={args.max_solve_rate:f}"]
    node_proc = subprocess.Popen(
        cmd, cwd=ROOT, stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    rclpy.init()
    node = rclpy.create_node("node_bench")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    arrivals: dict[float, float] = {}

    def on_diag(msg: DiagnosticArray) -> None:
        # The solver status names the layout it answers (the header is the publish time).
        for status in msg.status:
            if status.name.endswith(": solver"):
                v = {kv.key: kv.value for kv in status.values}.get("layout_stamp_s", "")
                if v:
                    arrivals.setdefault(round(float(v), 6), time.time())

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    pub_par = node.create_publisher(DiagnosticArray, "traffic/vehicle_parameters", qos)
    pub_pos = node.create_publisher(JointState, "traffic/vehicle_positions", 10)
    pub_meas = node.create_publisher(Float64MultiArray, "modal/measured_frequencies", 10)
    # Plausible measurements: the bare frequencies lowered by 0.5 %, as traffic would.
    settings = load_monitor_settings(ROOT / "config" / "three_span_paper.yaml")
    measured = [0.995 * f for f in
                solve(Scenario(settings.bridge), modes=settings.modes).frequencies_hz]
    every = max(1, round(args.rate / args.measured_rate)) if args.measured_rate > 0 else 0
    ids, layout = node_traffic(args.vehicles)
    pub_par.publish(DiagnosticArray(status=[
        DiagnosticStatus(name=vid, values=[KeyValue(key="class", value=MIX[i % len(MIX)])])
        for i, vid in enumerate(ids)]))
    # Warm-up: wait for the node to answer.
    deadline = time.monotonic() + 30.0
    while not arrivals and time.monotonic() < deadline:
        pub_pos.publish(JointState(name=ids, position=list(layout(0.0))))
        ex.spin_once(timeout_sec=0.1)
    if not arrivals:
        print("node did not answer:", node_proc.stderr.read() if node_proc.poll() else "")
        return 1
    time.sleep(1.0)
    arrivals.clear()
    rss0, cpu0, t0 = proc_rss_mb(node_proc.pid), proc_cpu_s(node_proc.pid), time.time()
    sent: list[float] = []
    period = 1.0 / args.rate
    next_t = time.monotonic()
    rss_trace, next_rss = [], t0 + 60.0
    while time.time() - t0 < args.duration:
        if time.time() >= next_rss:                     # the resident set once a minute
            rss_trace.append(proc_rss_mb(node_proc.pid))
            next_rss += 60.0
        now = time.time()
        msg = JointState(name=ids, position=list(layout(now - t0)))
        msg.header.stamp.sec = int(now)
        msg.header.stamp.nanosec = int((now - int(now)) * 1e9)
        pub_pos.publish(msg)
        sent.append(round(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9, 6))
        if every and len(sent) % every == 0:
            pub_meas.publish(Float64MultiArray(data=measured))
        next_t += period
        while True:
            left = next_t - time.monotonic()
            if left <= 0:
                break
            ex.spin_once(timeout_sec=min(left, 0.005))
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.01)
    wall = time.time() - t0
    cpu = proc_cpu_s(node_proc.pid) - cpu0
    rss1 = proc_rss_mb(node_proc.pid)
    lat = np.array([arrivals[s] - s for s in sent if s in arrivals]) * 1e3
    node_proc.send_signal(2)
    rc = node_proc.wait(timeout=20)
    print("| layouts sent | predicted | latency p50 (ms) | p99 (ms) | max (ms) | node CPU "
          "(% of a core) | RSS start → end (MB) | node exit |")
    print("|---|---|---|---|---|---|---|---|")
    cap = "config" if args.max_solve_rate is None else f"{args.max_solve_rate:g}/s"
    print(f"| {len(sent)} at {args.rate:g}/s, {args.vehicles} vehicles, {args.duration:g} s, "
          f"measured {args.measured_rate:g}/s, solve cap {cap} | "
          f"{lat.size} | {np.percentile(lat, 50):.1f} | {np.percentile(lat, 99):.1f} | "
          f"{lat.max():.1f} | {100 * cpu / wall:.0f} | {rss0:.0f} → {rss1:.0f} | {rc} |")
    if rss_trace:
        print("\nRSS each minute (MB): " + ", ".join(f"{r:.1f}" for r in [rss0, *rss_trace, rss1]))
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
