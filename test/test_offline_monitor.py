"""``bridge-modal monitor``: a recording of accelerations and traffic, judged window by window
by the identifier's and the monitor's own code, offline. Oracles: the exact solver's frequency
shift for a known damage, independent MCAP readers, the recording's own facts."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bridge_modal import Scenario, solve, twin
from bridge_modal.core.model import Bridge
from bridge_modal.core.tracking import Tracker
from bridge_modal.workflows.node_config import load_monitor_settings
from bridge_modal.workflows.twin_bag import write_twin_bag
from bridge_modal.offline_monitor import (SPAN_FIELDS, WINDOW_FIELDS,
                                          identifier_from_recording, monitor_recording,
                                          write_windows_csv)
from conftest import ROOT
from readers import with_rosbags

BIN = Path(sys.executable).parent
CONFIG = ROOT / "config" / "three_span_paper.yaml"
BAG5 = ROOT / "bags" / "5_twin_damaged_three_span.mcap"


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / "bridge-modal"), *args], capture_output=True, text=True,
                          timeout=600)


def test_monitor_judges_a_twin_bag_per_window_and_mode(tmp_path):
    out = tmp_path / "judged"
    r = cli("monitor", str(BAG5), "--config", str(CONFIG), "--out", str(out))
    assert r.returncode == 0, r.stderr
    rows = list(csv.DictReader((out / "windows.csv").open()))
    assert tuple(rows[0]) == WINDOW_FIELDS
    settings = load_monitor_settings(CONFIG)
    # 480 s recorded: windows of a third (160 s) with half overlap end at 160, 240, … 480 s.
    starts = sorted({float(x["window_start_s"]) for x in rows})
    assert starts == pytest.approx([0.0, 80.0, 160.0, 240.0, 320.0], abs=1e-6)
    assert len(rows) == len(starts) * settings.modes
    assert [int(x["mode"]) for x in rows[:settings.modes]] == list(range(1, settings.modes + 1))
    for x in rows:
        assert x["level"] in ("OK", "WARN", "ERROR", "STALE")
        if x["identified_hz"] == "":
            # Not identified: STALE with the reason, never WARN.
            assert x["level"] == "STALE" and x["reason"], x
        else:
            assert abs(float(x["error_percent"])) <= 5.0 + 1e-9        # the matching band
            assert float(x["mac"]) >= 0.8
    # The bag's metadata names the damage; the summary says so, and the plot was drawn.
    assert "event at 120 s: damage: span 1 loses 4 % of its EI" in r.stdout
    assert (out / "monitor.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # What the nodes would have published, read back by an independent reader.
    topics = with_rosbags(out / "outputs.mcap")
    assert len(topics["/modal/identified_modes"]) == len(starts)
    assert len(topics["/modal/measured_frequencies"]) == len(starts)
    assert topics["/diagnostics"] and topics["/modal/predicted_frequencies"]
    first = topics["/modal/identified_modes"][0]["status"]
    keys = {kv["key"] for kv in first[1]["values"]}
    assert {"frequency_hz", "frequency_std_hz", "bare_mode", "mac", "shape"} <= keys
    # Never over a file it did not make: a second run into the same folder is refused.
    again = cli("monitor", str(BAG5), "--config", str(CONFIG), "--out", str(out))
    assert again.returncode == 2 and "exists" in again.stderr
    assert len(again.stderr.strip().splitlines()) == 1


def test_monitor_is_deterministic_and_reads_a_split_recording(tmp_path):
    settings = load_monitor_settings(CONFIG)
    ident = identifier_from_recording([BAG5], settings)
    a = monitor_recording([BAG5], settings, ident)
    write_windows_csv(a.rows, tmp_path / "a.csv")
    b = monitor_recording([BAG5], settings, ident)
    write_windows_csv(b.rows, tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert a.windows == 5 and not a.failed and a.messages > 100_000


def test_bad_monitor_input_is_one_line_and_exit_2(tmp_path):
    for args, words in (
            (["monitor", "missing.mcap", "--config", str(CONFIG), "--out", str(tmp_path)],
             "no such file"),
            (["monitor", str(BAG5), "--config", str(CONFIG), "--positions", "1,2",
              "--out", str(tmp_path / "p")], "--positions: expected 4 values"),
            (["monitor", str(BAG5), "--config", str(CONFIG), "--positions", "1,x",
              "--out", str(tmp_path / "q")], "--positions")):
        r = cli(*args)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], r.stderr


def test_replay_of_accelerations_without_frequencies_names_monitor(tmp_path):
    r = cli("replay", str(BAG5), "--config", str(CONFIG), "--out", str(tmp_path))
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1
    assert "no measured frequencies" in r.stderr and "bridge-modal monitor" in r.stderr


def _recording(tmp_path: Path, name: str, damage: bool):
    """Five minutes of a parked truck and a car on the three-span bridge, the middle span
    (0-based span 1) 4 % softer from the start when ``damage``; same seed either way."""
    run = dict(
        bridge=dict(spans=[25.0, 30.0, 25.0], flexural_rigidity=7.9586e10,
                    mass_per_length=2.0e4),
        vehicle_classes=str(ROOT / "config" / "vehicle_classes.yaml"),
        vehicles=[dict(id="truck", x=34.0, speed_m_s=0.0, **{"class": "anchor_truck"}),
                  dict(id="car", x=60.0, speed_m_s=0.0, **{"class": "car"})],
        sensors=[dict(name=f"a{i}", x=x) for i, x in enumerate([12.5, 33.0, 47.0, 67.5])],
        duration_s=300.0, sample_rate_hz=60.0, damping_ratio=0.015, roughness="none",
        ambient="default", temperature=15.0, seed=77,
        noise={"acceleration_m_s2_per_sqrt_hz": 2e-5})
    if damage:
        run["damage"] = [dict(span=1, loss=0.04, start_s=0.0, end_s=0.0)]
    r = twin.load_run(run)
    path = tmp_path / f"{name}.mcap"
    write_twin_bag(path, r, twin.simulate(r))
    return path, r


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """The healthy and the damaged five-minute recordings (made once for the module)."""
    folder = tmp_path_factory.mktemp("recordings")
    return {name: _recording(folder, name, damage)
            for name, damage in (("healthy", False), ("damaged", True))}


def test_a_damaged_recording_shifts_each_mode_as_the_exact_solver_says(recordings):
    settings = load_monitor_settings(CONFIG)
    runs = {}
    for name, (bag, r) in recordings.items():
        runs[name] = monitor_recording([bag], settings, identifier_from_recording(
            [bag], settings, window_s=150.0))
    # The oracle: the exact solver's loaded bridge (the parked vehicles on it), healthy and
    # with span 1's EI 4 % lower, each bare mode's loaded counterpart tracked by shape.
    b = settings.bridge
    ei = b.flexural_rigidity[0]
    damaged = Bridge(b.spans, (ei, 0.96 * ei, ei), b.mass_per_length)
    vehicles = tuple(v.vehicle for v in r.vehicles)

    def loaded(bridge):
        bare = solve(Scenario(bridge), modes=settings.modes)
        res = solve(Scenario(bridge, vehicles), modes=settings.modes + 8)
        return np.array(Tracker(bridge, bare.modes).match(res.modes).frequencies_hz)

    exact = (loaded(damaged) / loaded(b) - 1) * 100
    errors = []
    for k in range(1, settings.modes + 1):
        h = [r for r in runs["healthy"].rows if r.mode == k]
        d = [r for r in runs["damaged"].rows if r.mode == k]
        assert len(h) == len(d) == 3
        # The traffic-compensated frequency (the figure to trend): its shift per window.
        shifts = [(y.compensated_hz / x.compensated_hz - 1) * 100 for x, y in zip(h, d)
                  if not (math.isnan(x.compensated_hz) or math.isnan(y.compensated_hz))]
        if len(shifts) >= 2:
            errors.append(float(np.median(shifts)) - exact[k - 1])
    # Five-minute recordings in 150 s windows: a window's frequency scatters by ~0.2 %.
    # Every mode's shift is found to within 0.25 % (the shifts are 0.4…1.2 %), and on
    # average to within 0.15 %.
    assert len(errors) >= 4
    assert max(abs(e) for e in errors) < 0.25, errors
    assert float(np.mean(np.abs(errors))) < 0.15, errors


def test_the_damaged_span_is_named_and_sized_and_the_healthy_one_is_not(recordings, tmp_path):
    # The twin's damage (outside the locator): span 1 (0-based), EI 4 % lower. One-minute
    # windows give seven window estimates in five minutes.
    last = {}
    for name, (bag, _) in recordings.items():
        out = tmp_path / name
        r = cli("monitor", str(bag), "--config", str(CONFIG), "--window-s", "60", "--out",
                str(out))
        assert r.returncode == 0, r.stderr
        rows = list(csv.DictReader((out / "spans.csv").open()))
        assert tuple(rows[0]) == SPAN_FIELDS
        assert {int(x["span"]) for x in rows} == {0, 1, 2}
        final = [x for x in rows if x["window_end_s"] == rows[-1]["window_end_s"]]
        last[name] = {int(x["span"]): x for x in final}
        assert (out / "spans.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert "where and how much" in r.stdout
        # A symmetric bridge: frequencies alone cannot tell its outer spans apart, and it says so.
        assert "cannot tell apart spans 0 and 2" in r.stdout
    d, h = last["damaged"], last["healthy"]
    assert d[1]["attribution"] == "span" and d[1]["named_spans"] == "1"
    # Sized as one span's change (the per-span fit spreads it over spans 0+2 too, which five
    # minutes of these modes tell apart from span 1 only weakly).
    change, sd = float(d[1]["one_span_change_percent"]), float(d[1]["one_span_std_percent"])
    assert abs(change - (-4.0)) <= 1.0 and abs(change / sd) > 3
    assert float(d[1]["ei_change_percent"]) < 0
    assert h[1]["attribution"] == "none"
