"""`bridge-modal simulate` and the bundled twin bags: what is written is what was simulated,
three independent readers agree on it, and nothing of the user's is overwritten."""

from __future__ import annotations

import json
import struct
import subprocess
import sys

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from bridge_modal import twin
from bridge_modal.twin.vbi import GRAVITY_M_S2
from conftest import ROOT

BAGS = ROOT / "bags"
CLASSES = str(ROOT / "config" / "vehicle_classes.yaml")


def small_run(**over) -> dict:
    run = dict(description="two seconds", bridge=dict(spans=[20.0, 20.0],
                                                      flexural_rigidity=6.0e10,
                                                      mass_per_length=1.5e4),
               vehicle_classes=CLASSES,
               vehicles=[dict(id="truck-1", x=-4.0, speed_m_s=15.0, **{"class": "anchor_truck"}),
                         dict(id="car-1", x=44.0, speed_m_s=-20.0, **{"class": "car"})],
               sensors=[dict(name="left", x=10.0), dict(name="right", x=31.0)],
               duration_s=2.0, sample_rate_hz=100.0, roughness="C", ambient="default",
               temperature={"mean_c": 4.0, "daily_amplitude_c": 3.0}, seed=11,
               noise={"acceleration_m_s2_per_sqrt_hz": 1e-4})
    run.update(over)
    return run


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bridge_modal", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sim")
    run_file = folder / "run.yaml"
    run_file.write_text(yaml.safe_dump(small_run()))
    r = cli("simulate", str(run_file), "--out", str(folder / "out"), "--plot", "--json")
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)
    resp = twin.simulate(twin.load_run(run_file))
    return folder, summary, resp


def test_simulate_writes_a_bag_and_a_picture(simulated):
    folder, summary, resp = simulated
    out = folder / "out"
    assert sorted(p.name for p in out.iterdir()) == ["run.mcap", "run.png"]
    assert (out / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert summary["samples"] == 201 == resp.t_s.size
    # 201 samples × 2 sensors, 21 traffic layouts, 3 temperatures, one announcement of both
    # vehicles (both are in the reported zone at t = 0).
    assert summary["messages"] == 402 + 21 + 3 + 1


def test_three_readers_decode_what_was_simulated(simulated):
    pytest.importorskip("rclpy")
    import readers
    folder, _, resp = simulated
    got = readers.all_readers(folder / "out" / "run.mcap")
    assert got["rosbags"] == got["mcap_ros2"] == got["rclpy"]
    msgs = got["rosbags"]
    for j, name in enumerate(("left", "right")):
        imu = msgs[f"/sensors/{name}/imu"]
        z = np.array([m["linear_acceleration"]["z"] for m in imu])
        np.testing.assert_allclose(z, resp.acceleration_m_s2[:, j] + GRAVITY_M_S2, rtol=1e-13)
        assert imu[0]["header"]["frame_id"] == name
        assert imu[0]["orientation_covariance"][0] == -1.0
        assert imu[0]["linear_acceleration_covariance"][0] == pytest.approx(1e-8 * 50.0)
        stamps = [m["header"]["stamp"]["sec"] * 10**9 + m["header"]["stamp"]["nanosec"]
                  for m in imu]
        assert np.all(np.diff(stamps) == 10**7)               # 100 Hz, integer nanoseconds
    temps = [m["temperature"] for m in msgs["/environment/temperature"]]
    np.testing.assert_allclose(temps, resp.temperature_c[::100], rtol=1e-14)
    params = msgs["/traffic/vehicle_parameters"]
    names = [s["name"] for m in params for s in m["status"]]
    assert names == ["truck-1", "car-1"]
    positions = msgs["/traffic/vehicle_positions"]
    # Reported: wheel 1 within 5 m of the deck's end, wheel 2 within 5 m of its start.
    assert positions[0]["name"] == ["truck-1", "car-1"]
    assert positions[0]["position"] == [-4.0, 44.0]
    assert positions[0]["velocity"] == [15.0, -20.0]
    x = np.array([m["position"] for m in positions])
    np.testing.assert_allclose(np.diff(x, axis=0), [[1.5, -2.0]] * 20, rtol=1e-9)


def test_bag_channels_say_what_a_player_needs(simulated):
    folder, _, _ = simulated
    with open(folder / "out" / "run.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    chans = {c.topic: c for c in summary.channels.values()}
    assert "best_effort" in chans["/sensors/left/imu"].metadata["offered_qos_profiles"]
    assert "reliable" in chans["/environment/temperature"].metadata["offered_qos_profiles"]
    assert chans["/sensors/left/imu"].metadata["topic_type_hash"].startswith("RIHS01_")
    assert meta["bridge_modal"]["synthetic"] == "true"
    assert "twin" in meta["bridge_modal"]["simulated_by"]
    assert json.loads(meta["bridge_modal"]["sensors"]) == {"left": 10.0, "right": 31.0}


def test_simulate_never_overwrites_without_being_asked(simulated, tmp_path):
    folder, _, _ = simulated
    out = tmp_path / "out"
    out.mkdir()
    (out / "run.mcap").write_bytes(b"yesterday's recording")
    run_file = folder / "run.yaml"
    r = cli("simulate", str(run_file), "--out", str(out))
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "exists" in r.stderr and "--overwrite" in r.stderr
    assert (out / "run.mcap").read_bytes() == b"yesterday's recording"
    assert sorted(p.name for p in out.iterdir()) == ["run.mcap"]     # no partial file left
    r = cli("simulate", str(run_file), "--out", str(out), "--overwrite")
    assert r.returncode == 0, r.stderr
    assert (out / "run.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"


@pytest.mark.parametrize("change, words", [
    ({"sensors": [{"name": "s", "x": 55.0}]}, ["sensors[0]", "x", "55.0"]),
    ({"roughness": "Z"}, ["roughness", "'Z'"]),
    ({"damping_ratio": -0.1}, ["damping_ratio", "-0.1"]),
    ({"duration_s": 0}, ["duration_s", "0"]),
    ({"time_step_s": 0.003}, ["time_step_s", "0.003"]),
    ({"vehicles": [{"id": "a", "x": 0.0, "class": "car"}]}, ["vehicles[0]", "speed_m_s"]),
    ({"vehicles": [{"id": "a", "x": 0.0, "speed_m_s": 3, "class": "bus"}]},
     ["vehicles[0]", "class", "'bus'"]),
    ({"temperature": {"series": {"t_s": [0, 5, 2], "temperature_c": [1, 2, 3]}}},
     ["temperature", "t_s"]),
    ({"damage": [{"span": 4, "loss": 0.1}]}, ["damage[0]", "span", "4"]),
    ({"damage": [{"span": 0, "loss": 1.5}]}, ["damage[0]", "loss", "1.5"]),
    ({"ambient": {"band_hz": [5.0, 2.0]}}, ["ambient", "band_hz"]),
    ({"traffic": {"classes": {"lorry": 1.0}}}, ["traffic", "'lorry'"]),
    ({"speed": 3}, ["unknown key", "'speed'"]),
])
def test_bad_run_files_get_one_line_naming_the_field(tmp_path, change, words):
    run_file = tmp_path / "bad.yaml"
    run_file.write_text(yaml.safe_dump(small_run(**change)))
    r = cli("simulate", str(run_file), "--out", str(tmp_path / "o"))
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("bridge-modal: error: ") and r.stderr.count("\n") == 1
    assert "Traceback" not in r.stderr
    for w in words:
        assert w in r.stderr, (w, r.stderr)
    assert not (tmp_path / "o" / "run.mcap").exists()


from test_bags import make_bags  # noqa: E402  (the generator, loaded once)


def test_all_bundled_bags_together_are_at_most_10_mb():
    names = list(make_bags.BAGS.values()) + [b for b, _ in make_bags.TWIN_BAGS.values()]
    assert sum((BAGS / n).stat().st_size for n in names) <= 10 * 1024 * 1024


def _raw(path) -> dict[str, list[bytes]]:
    out: dict[str, list[bytes]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for _s, channel, msg in reader.iter_messages(log_time_order=True):
            out.setdefault(channel.topic, []).append((msg.log_time, bytes(msg.data)))
    return out, meta


@pytest.mark.parametrize("bag", sorted(make_bags.TWIN_BAGS))
def test_generator_reproduces_the_committed_twin_bag(bag, tmp_path):
    name = make_bags.TWIN_BAGS[bag][0]
    fresh = tmp_path / name
    make_bags.write_twin(bag, fresh)
    got, meta_got = _raw(fresh)
    want, meta_want = _raw(BAGS / name)
    assert meta_got == meta_want and meta_want["bridge_modal"]["synthetic"] == "true"
    assert sorted(got) == sorted(want)
    for topic in want:
        assert [t for t, _ in got[topic]] == [t for t, _ in want[topic]]
        if topic.endswith("/imu"):
            # The accelerations to round-off (another BLAS may order sums differently); the
            # z offset is the one the encoder used for this frame id.
            z = lambda rows: np.array([struct.unpack_from("<d", d, len(d) - 80)[0]  # noqa
                                       for _, d in rows])
            np.testing.assert_allclose(z(got[topic]), z(want[topic]), rtol=1e-9, atol=1e-12)
            assert [d[:-80] for _, d in got[topic]] == [d[:-80] for _, d in want[topic]]
        else:
            assert got[topic] == want[topic]


@pytest.mark.parametrize("over, words", [
    (dict(duration_s=1e9), "duration_s: must be <= 604800"),
    (dict(sample_rate_hz=1e7), "sample_rate_hz: must be <= 10000"),
    (dict(duration_s=600000.0, sample_rate_hz=5000.0), "samples, more than"),
    (dict(vehicles=[dict(id="x", x=0.0, speed_m_s=1e9, **{"class": "car"})]),
     "speed_m_s: must be <= 100"),
    (dict(traffic=dict(vehicles_per_minute=1e9, classes=dict(car=1.0))),
     "vehicles_per_minute: must be <= 600"),
    (dict(duration_s=600000.0, traffic=dict(vehicles_per_minute=500, classes=dict(car=1.0))),
     "vehicles, more than"),
    (dict(temperature=dict(alpha_per_c=1.0)), "alpha_per_c"),
])
def test_runs_beyond_what_can_be_simulated_are_refused_at_once_with_the_bound(tmp_path, over,
                                                                             words):
    run_file = tmp_path / "run.yaml"
    run_file.write_text(yaml.safe_dump(small_run(**over)))
    r = cli("simulate", str(run_file), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and r.stderr.count("\n") == 1, r.stderr
    assert words in r.stderr


def test_an_existing_output_is_refused_before_the_run_is_loaded(tmp_path):
    # Even a run that would take long to load (a week of dense traffic) is not loaded first.
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "run.mcap").write_bytes(b"mine")
    run_file = tmp_path / "run.yaml"
    run_file.write_text(yaml.safe_dump(small_run(duration_s=1e9)))
    r = cli("simulate", str(run_file), "--out", str(tmp_path / "out"))
    assert r.returncode == 2 and "exists" in r.stderr
    assert (tmp_path / "out" / "run.mcap").read_bytes() == b"mine"


def test_sigterm_stops_a_long_simulation_cleanly(tmp_path):
    # Two hours at 100 Hz takes far longer than the signal: stopped at once, one line, status
    # 128 + 15 (a job cut short is not a success), and no half-written file left behind.
    import signal
    import time
    run_file = tmp_path / "run.yaml"
    run_file.write_text(yaml.safe_dump(small_run(duration_s=7200.0, vehicles=[])))
    proc = subprocess.Popen([sys.executable, "-m", "bridge_modal", "simulate", str(run_file),
                             "--out", str(tmp_path / "out")], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    time.sleep(4.0)
    assert proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "stopped by SIGTERM" in err and "Traceback" not in err
    assert list((tmp_path / "out").iterdir()) == [] if (tmp_path / "out").exists() else True
