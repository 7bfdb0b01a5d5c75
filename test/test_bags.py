"""The bundled bags: small, readable by three independent readers, reproduced by their
generator, labelled synthetic, and telling the healthy bridge from the damaged one."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

from bridge_modal.io.bag import read_bag
from bridge_modal.report import levels_reached
from conftest import ROOT

BAGS = ROOT / "bags"


def _generator():
    spec = importlib.util.spec_from_file_location("make_bags", BAGS / "make_bags.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


make_bags = _generator()


def test_bags_are_small():
    total = sum((BAGS / name).stat().st_size for name in make_bags.BAGS.values())
    assert total <= 2 * 1024 * 1024


@pytest.mark.parametrize("bag", sorted(make_bags.BAGS))
def test_generator_reproduces_the_committed_bag(bag):
    pytest.importorskip("rclpy")
    import readers
    path = BAGS / make_bags.BAGS[bag]
    got = readers.all_readers(path)
    assert got["rosbags"] == got["mcap_ros2"] == got["rclpy"]
    want, meta = make_bags.messages(bag)
    by_topic: dict[str, list] = {}
    for topic, _t, msg in want:
        by_topic.setdefault(topic, []).append(msg)
    assert set(got["rosbags"]) == set(by_topic)
    for topic, msgs in by_topic.items():
        want_plain = [readers.plain(m) for m in msgs]
        if topic == "/modal/measured_frequencies":
            # Solved frequencies of 20-odd-vehicle layouts: equal to the rounding noise of F
            # there (~1e-12), so a change in how the solver finishes a root does not call for
            # regenerated bags. Everything else is compared exactly.
            assert len(got["rosbags"][topic]) == len(want_plain)
            for a, b in zip(got["rosbags"][topic], want_plain):
                np.testing.assert_allclose(a["data"], b["data"], rtol=1e-11, atol=0)
        else:
            assert got["rosbags"][topic] == want_plain, topic
    from mcap.reader import make_reader
    with open(path, "rb") as f:
        (record,) = [m for m in make_reader(f).iter_metadata() if m.name == "bridge_modal"]
    assert record.metadata == meta and record.metadata["synthetic"] == "true"


def test_bag1_is_one_truck_crossing_at_15_m_per_s():
    layouts = [(m.log_time_ns, list(m.message.name), list(m.message.position))
               for m in read_bag(BAGS / make_bags.BAGS[1])
               if m.topic == "/traffic/vehicle_positions" and m.message.name]
    assert {tuple(n) for _, n, _ in layouts} == {("truck-1",)}
    t = np.array([x[0] for x in layouts]) * 1e-9
    x = np.array([p[0] for _, _, p in layouts])
    assert np.allclose(np.diff(x) / np.diff(t), 15.0, rtol=1e-3)
    assert x[0] < 0 and x[-1] > 40.0          # enters and leaves the 2 × 20 m deck


def test_bag2_has_both_directions_and_a_convoy():
    ids = set()
    for m in read_bag(BAGS / make_bags.BAGS[2]):
        if m.topic == "/traffic/vehicle_positions":
            ids.update(m.message.name)
            v = np.array(m.message.velocity)
            if v.size:
                assert set(np.sign(v)) <= {-1.0, 1.0}
    kinds = {i.split("-")[0] for i in ids}
    assert {"car", "van", "truck", "convoy"} <= kinds
    speeds = set()
    for m in read_bag(BAGS / make_bags.BAGS[2]):
        if m.topic == "/traffic/vehicle_positions":
            speeds.update(np.sign(m.message.velocity).tolist())
    assert speeds == {-1.0, 1.0}


def test_healthy_bag_stays_ok_and_damaged_bag_goes_to_error(offline_replays):
    healthy = offline_replays[make_bags.BAGS[2]]
    damaged = offline_replays[make_bags.BAGS[3]]
    assert not healthy.problems and not damaged.problems
    assert "ERROR" not in levels_reached(healthy.rows)
    assert {"WARN", "ERROR"} <= levels_reached(damaged.rows)

    def mean_shift(rows, lo, hi):
        vals = [m.deviation_percent for r in rows if lo <= r.t_s <= hi and
                r.event == "measurement" for m in r.modes if not math.isnan(m.deviation_percent)]
        return float(np.mean(vals))
    # Same traffic; the traffic-compensated frequency drifts down only where the stiffness falls.
    assert abs(mean_shift(healthy.rows, 130, 180)) < 0.1
    assert mean_shift(damaged.rows, 0, 25) == pytest.approx(mean_shift(healthy.rows, 0, 25),
                                                            abs=0.1)
    assert mean_shift(damaged.rows, 130, 180) < -0.5


def _mcap_reader(path):
    """mcap's own reader, in log-time order: (topic, log time, publish time, data)."""
    from mcap.reader import make_reader
    with open(path, "rb") as fh:
        return [(c.topic, m.log_time, m.publish_time, m.data)
                for _, c, m in make_reader(fh).iter_messages(log_time_order=True)]


def _ours(path):
    return [(m.topic, m.log_time_ns, m.publish_time_ns, m.data)
            for m in read_bag(path, decode=False)]


@pytest.mark.parametrize("bag", sorted(make_bags.BAGS))
def test_our_chunk_reader_yields_what_mcaps_reader_does(bag):
    path = BAGS / make_bags.BAGS[bag]
    assert _ours(path) == _mcap_reader(path)


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_our_chunk_reader_orders_overlapping_chunks_as_mcap_does(tmp_path, compression):
    # Messages written out of log-time order in small chunks: the chunks overlap in time and
    # hold unsorted messages; ties in log time too. mcap's reader is the oracle.
    from mcap.writer import CompressionType, Writer
    path = tmp_path / f"{compression}.mcap"
    rng = np.random.default_rng(4)
    kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[compression]
    with open(path, "wb") as fh:
        w = Writer(fh, chunk_size=2000, compression=kind)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        chans = [w.register_channel(f"/t{j}", "cdr", sid) for j in range(3)]
        for i in range(3000):
            t = int(1e9 + 1e6 * (i + rng.integers(-40, 40)))
            w.add_message(chans[i % 3], log_time=t, publish_time=t + 7,
                          data=i.to_bytes(4, "little") * int(rng.integers(1, 9)))
        w.finish()
    ours, theirs = _ours(path), _mcap_reader(path)
    assert len(ours) == 3000 and [m[1] for m in ours] == sorted(m[1] for m in ours)
    assert ours == theirs
