"""modal_identifier in real time: five accelerometers at 200 Hz published over DDS into the
node (a separate process), its CPU share and resident set, and how long its identifications
took.

    .venv/bin/python bench/identifier_bench.py [--duration 120] [--window 60]

The publisher replays a twin run (25 + 30 + 25 m under traffic) in real time, one Imu message
per sensor and sample; the node identifies windows of ``--window`` s with 50 % overlap. CPU is
the node's user + system time over the run divided by the wall time (100 % = one core).
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))
BIN = Path(sys.executable).parent


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=120.0)
    ap.add_argument("--window", type=float, default=60.0)
    args = ap.parse_args()
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Imu

    from twin_bench import run_dict, traffic
    from bridge_modal import twin
    resp = twin.simulate(twin.load_run(run_dict(args.duration / 60.0 + 0.1,
                                                traffic(int(args.duration / 20) + 1,
                                                        args.duration / 60.0))))
    acc = resp.acceleration_m_s2
    names = [f"s{i}" for i in range(acc.shape[1])]
    domain = str(random.randint(100, 160))
    env = dict(os.environ, ROS_DOMAIN_ID=domain, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    node = subprocess.Popen([str(BIN / "modal_identifier"), "--ros-args",
                             "-p", f"sensors:=[{','.join(names)}]",
                             "-p", "sensor_positions_m:=[8.3,16.7,40.0,62.5,71.0]",
                             "-p", "sample_rate_hz:=200.0", "-p", f"window_s:={args.window}",
                             "-p", "f_min_hz:=2.0", "-p", "f_max_hz:=20.0"],
                            env=env, stdin=subprocess.DEVNULL)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(domain))
    pub_node = rclpy.create_node("imu_publisher", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(pub_node)
    windows: list[float] = []
    pub_node.create_subscription(DiagnosticArray, "modal/identified_modes",
                                 lambda m: windows.append(time.monotonic()), 10)
    pubs = [pub_node.create_publisher(Imu, f"sensors/{n}/imu", 50) for n in names]
    try:
        end = time.monotonic() + 20
        while any(p.get_subscription_count() == 0 for p in pubs) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        c0, t0 = cpu_s(node.pid), time.monotonic()
        rss0 = rss_mb(node.pid)
        stamp0 = 1_780_300_800 * 10**9
        n = int(args.duration * 200)
        for k in range(n):
            target = t0 + k / 200.0
            while (now := time.monotonic()) < target:
                ex.spin_once(timeout_sec=max(0.0, target - now))
            for j, p in enumerate(pubs):
                msg = Imu()
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(
                    stamp0 + k * 5_000_000, 10**9)
                msg.linear_acceleration.z = float(acc[k, j]) + 9.80665
                p.publish(msg)
        wall = time.monotonic() - t0
        # CPU over the same interval as the wall time (the run); the last window's
        # identification, which runs after the publishing stopped, is counted apart.
        cpu_run = cpu_s(node.pid) - c0
        end = time.monotonic() + 5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.1)
        cpu = cpu_s(node.pid) - c0
        print(f"{len(names)} sensors at 200 Hz for {args.duration:g} s, windows of "
              f"{args.window:g} s (50 % overlap)")
        print(f"  node CPU during the run: {100 * cpu_run / wall:.1f} % of a core "
              f"(with the last window's identification after it: {100 * cpu / wall:.1f} %)   "
              f"resident set {rss0:.0f} → {rss_mb(node.pid):.0f} MB   windows identified: "
              f"{len(windows)}")
    finally:
        node.send_signal(2)
        node.wait(timeout=20)
        ex.shutdown()
        pub_node.destroy_node()
        ctx.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
