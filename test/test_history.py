"""The window history (io/history.py): one SQLite file per bridge, one transaction per window,
rows only added, foreign files left byte for byte; read back by plain SQL (an independent
reader), by the baseline fit and by `bridge-modal history`; written by the node over DDS."""

from __future__ import annotations

import json
import math
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bridge_modal.core.model import Bridge
from bridge_modal.errors import BridgeModalError
from bridge_modal.io.history import (HistoryWriter, WindowHistory, WindowRecord, read_history)

BRIDGE = Bridge((25.0, 30.0, 25.0), 7.9586e10, 2.0e4)
CLI = Path(sys.executable).parent / "bridge-modal"


def record(i: int, f=(4.2, 6.2, 7.9), T=10.0, spans=(0.1, -0.2, 0.3)) -> WindowRecord:
    n = len(f)
    return WindowRecord(i * 600_000_000_000, (i + 1) * 600_000_000_000, T, "OK", "MONITORING",
                        tuple(f), tuple(f), tuple(f), tuple(x * (1 + 1e-3 * i) for x in f),
                        (0.001,) * n, (0.5,) * n, ("OK",) * n, tuple(spans), (0.4,) * 3,
                        (0.25,) * 3, "none")


def test_windows_round_trip_once_each_and_are_only_ever_added(tmp_path):
    path = tmp_path / "h.sqlite"
    h = WindowHistory(path, BRIDGE)
    assert [h.append(record(i)) for i in range(3)] == [True] * 3
    assert h.append(record(1)) is False                  # the same window again: once
    h.close()
    # An independent reader: plain SQL.
    con = sqlite3.connect(path)
    assert con.execute("SELECT count(*) FROM windows").fetchone() == (3,)
    assert con.execute("SELECT compensated_hz FROM modes m JOIN windows w ON m.window_id = "
                       "w.id WHERE w.end_ns = ? AND m.mode = 2",
                       (2 * 600_000_000_000,)).fetchone()[0] == pytest.approx(6.2 * 1.001)
    before = con.execute("SELECT * FROM modes ORDER BY window_id, mode").fetchall()
    con.close()
    # Reopened (a restart): appended to, earlier rows untouched.
    h = WindowHistory(path, BRIDGE)
    assert h.append(record(7, T=math.nan))
    h.close()
    con = sqlite3.connect(path)
    rows = con.execute("SELECT * FROM modes ORDER BY window_id, mode").fetchall()
    assert rows[:len(before)] == before and len(rows) == len(before) + 3
    assert con.execute("SELECT temperature_c FROM windows WHERE end_ns = ?",
                       (8 * 600_000_000_000,)).fetchone() == (None,)
    con.close()
    t = read_history(path)
    assert t.end_s.tolist() == [600.0, 1200.0, 1800.0, 4800.0]
    assert t.frequency_hz.shape == (4, 3) and math.isnan(t.temperature_c[-1])
    assert t.span_change_percent[0].tolist() == [0.1, -0.2, 0.3]


def test_a_window_is_all_or_nothing(tmp_path):
    path = tmp_path / "h.sqlite"
    h = WindowHistory(path, BRIDGE)
    h.append(record(0))
    bad = record(1, spans=(0.1, 0.2, 0.3))
    bad = WindowRecord(**{**bad.__dict__, "span_std_percent": (0.4,)})   # fails mid-window
    with pytest.raises(IndexError):
        h.append(bad)
    h.close()
    con = sqlite3.connect(path)
    assert con.execute("SELECT count(*) FROM windows").fetchone() == (1,)
    assert con.execute("SELECT count(*) FROM modes").fetchone() == (3,)
    assert con.execute("SELECT count(*) FROM spans").fetchone() == (3,)
    con.close()


@pytest.mark.parametrize("kind", ["text", "other_sqlite", "other_bridge", "directory"])
def test_a_foreign_or_corrupt_file_is_one_line_and_left_as_it_is(tmp_path, kind):
    path = tmp_path / "h.sqlite"
    if kind == "text":
        path.write_text("window_end_s,f\n1,2\n")
    elif kind == "other_sqlite":
        con = sqlite3.connect(path)
        con.execute("CREATE TABLE notes (x TEXT)")
        con.commit()
        con.close()
    elif kind == "other_bridge":
        WindowHistory(path, Bridge((30.0,), 1e10, 1e4)).close()
    else:
        path.mkdir()
    before = None if kind == "directory" else path.read_bytes()
    with pytest.raises(BridgeModalError) as exc:
        WindowHistory(path, BRIDGE)
    assert "\n" not in str(exc.value) and str(path) in str(exc.value)
    assert ("left as it is" in str(exc.value))
    if before is not None:
        assert path.read_bytes() == before
    r = subprocess.run([str(CLI), "history", str(path)], capture_output=True, text=True)
    if kind == "other_bridge":
        assert r.returncode == 0 and "0 windows" in r.stdout    # a history: any bridge's reads
    else:
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    if before is not None:
        assert path.read_bytes() == before


def test_a_failing_store_keeps_the_windows_and_writes_them_when_it_comes_back(tmp_path):
    path = tmp_path / "h.sqlite"
    w = HistoryWriter(WindowHistory(path, BRIDGE))
    f = [4.2, 6.2, 7.9]
    assert w.write(0.0, 600.0, 10.0, f, f, f, f) == ""
    w.history.close()                                 # the disk goes away
    problem = w.write(600.0, 1200.0, 10.0, f, f, f, f)
    assert "not written" in problem and "1 window(s) kept" in problem
    problem = w.write(1200.0, 1800.0, 10.0, f, f, f, f)
    assert "2 window(s) kept" in problem
    w.history = WindowHistory(path, BRIDGE)           # back
    assert w.write(1800.0, 2400.0, 10.0, f, f, f, f) == "" and not w.pending
    assert read_history(path).end_s.tolist() == [600.0, 1200.0, 1800.0, 2400.0]


def test_a_baseline_is_fitted_from_a_history_and_the_cli_summarises_it(tmp_path):
    rng = np.random.default_rng(2)
    path = tmp_path / "h.sqlite"
    h = WindowHistory(path, BRIDGE)
    T = 10 + 8 * np.sin(np.arange(200) / 20)
    for i in range(200):
        f = np.array([4.2, 6.2, 7.9]) * (1 - 0.002 * (T[i] - 10)) * (1 + rng.normal(0, 5e-4, 3))
        h.append(WindowRecord(i * 600_000_000_000, (i + 1) * 600_000_000_000, float(T[i]),
                              "STALE", "", tuple(f), tuple(f), (4.2, 6.2, 7.9), tuple(f),
                              (math.nan,) * 3, (math.nan,) * 3, ("STALE",) * 3))
    h.close()
    r = subprocess.run([str(CLI), "baseline", "fit", str(path), "--out",
                        str(tmp_path / "b.json"), "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    b = json.loads((tmp_path / "b.json").read_text())["baseline"]
    slopes = np.array([c[1] for c in b["coefficients"]])
    assert np.allclose(slopes, -0.002 * np.array([4.2, 6.2, 7.9]), rtol=0.1)   # the truth
    r = subprocess.run([str(CLI), "history", str(path), "--json", "--png",
                        str(tmp_path / "h.png")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["windows"] == 200 and doc["modes_found"] == [200, 200, 200]
    assert doc["bridge"]["spans"] == [25.0, 30.0, 25.0]
    assert (tmp_path / "h.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_node_keeps_every_judged_window_and_refuses_a_foreign_file(tmp_path):
    pytest.importorskip("rclpy")
    from test_health_node import BARE, HealthHarness, healthy_hz
    path = tmp_path / "h.sqlite"
    rng = np.random.default_rng(4)
    h = HealthHarness(history_file=str(path), baseline_file=str(tmp_path / "b.json"))
    try:
        h.send_layout([], [], stamp=1_780_300_000.0)
        h.wait_prediction(BARE)
        for i in range(3):
            h.send_window(i, healthy_hz(10.0, rng), 10.0)
    finally:
        h.close()
    con = sqlite3.connect(path)
    assert con.execute("SELECT count(*) FROM windows").fetchone() == (3,)
    got = [r[0] for r in con.execute("SELECT bare_hz FROM modes m JOIN windows w ON "
                                     "m.window_id = w.id WHERE w.id = 1 ORDER BY mode")]
    con.close()
    assert np.allclose(got, BARE, rtol=1e-12)
    foreign = tmp_path / "notes.sqlite"
    foreign.write_bytes(b"SQLite format 3\x00" + b"\x00" * 200)
    before = foreign.read_bytes()
    h = HealthHarness(history_file=str(foreign))
    try:
        h.send_layout([], [], stamp=1_780_300_000.0)
        h.wait_prediction(BARE)
        assert h.spin_until(lambda: h.solver_status() is not None and
                            "monitoring goes on without a history" in h.solver_status().message,
                            10), h.solver_status()
        assert h.solver_status().level == bytes([2])
    finally:
        h.close()
    assert foreign.read_bytes() == before


def _settings(bridge, modes: int):
    """The monitor's settings for ``bridge`` and ``modes`` bare modes."""
    from bridge_modal.monitoring import MonitorSettings
    return MonitorSettings({"bridge.spans": list(bridge.spans), "modes": modes,
                            "bridge.flexural_rigidity": list(bridge.flexural_rigidity),
                            "bridge.mass_per_length": list(bridge.mass_per_length)})


def test_a_restart_takes_up_the_span_evidence_the_history_kept(tmp_path):
    # Thirty windows of the middle span 3 % softer (the exact solver's frequencies of that
    # bridge, 0.05 % scatter), judged against the bare model and kept. A monitor started
    # afresh on the file holds the same per-span estimate the live one ended with, and it
    # names the span that was softened, by about the amount put in.
    from bridge_modal import solve
    from bridge_modal.core.model import Scenario
    from bridge_modal.monitoring.locator import SpanTracker
    from bridge_modal.monitoring import MeasurementState
    bridge = Bridge((20.0, 34.0, 27.0), (6e10, 9e10, 7e10), (1.8e4, 2.2e4, 2.0e4))
    bare = np.array(solve(Scenario(bridge), modes=4).frequencies_hz)
    ei = list(bridge.flexural_rigidity)
    ei[1] *= 0.97
    hurt = np.array(solve(Scenario(Bridge(bridge.spans, tuple(ei), bridge.mass_per_length)),
                          modes=4).frequencies_hz)
    rng = np.random.default_rng(7)
    live = SpanTracker(bridge, 4)
    path = tmp_path / "h.sqlite"
    w = HistoryWriter(WindowHistory(path, bridge))
    for i in range(30):
        f = hurt * (1 + rng.normal(0, 5e-4, 4))
        est = live.window(600.0 * i, 600.0 * (i + 1), f, bare)
        assert w.write(600.0 * i, 600.0 * (i + 1), math.nan, f, f, bare, f, None, est) == ""
    w.history.close()
    fresh = MeasurementState(_settings(bridge, 4))
    assert fresh.span_estimate is None
    # (Against the bare model each mode's scatter is learnt: the first two windows weigh
    # nothing.)
    assert fresh.resume(read_history(path)) == live.locator.windows == 28
    got, want = fresh.span_estimate, live.last
    assert got.change_percent == pytest.approx(want.change_percent, abs=1e-9)
    assert got.std_percent == pytest.approx(want.std_percent, abs=1e-9)
    assert got.attribution == "span" and got.spans == (1,)
    assert got.one_span_percent == pytest.approx(-3.0, abs=0.2)
    # The same windows heard again (a recording replayed over the same time) add nothing.
    fresh.resume(read_history(path))
    assert fresh.spans.locator.windows == 28


def test_a_restart_takes_up_the_shapes_the_history_kept_too(tmp_path):
    # The symmetric bridge, span 0 2 % softer: only the shapes tell it from span 2. Thirty
    # windows with shapes at four sensors, kept; a monitor started afresh on the file holds
    # the live one's estimate — span 0 alone — and its shape rows.
    from bridge_modal import solve
    from bridge_modal.core.model import Scenario
    from bridge_modal.core.results import deflections_at
    from bridge_modal.monitoring import MeasurementState
    from bridge_modal.monitoring.locator import SpanTracker
    bridge = Bridge((25.0, 30.0, 25.0), 7.9586e10, 2.0e4)
    x = (12.5, 33.0, 47.0, 67.5)
    bare = np.array(solve(Scenario(bridge), modes=4).frequencies_hz)
    ei = list(bridge.flexural_rigidity)
    ei[0] *= 0.98
    r = solve(Scenario(Bridge(bridge.spans, tuple(ei), bridge.mass_per_length)), modes=4,
              n_samples=801)
    hurt, sh0 = np.array(r.frequencies_hz[:4]), deflections_at(r.modes[:4], x)
    rng = np.random.default_rng(8)
    live = SpanTracker(bridge, 4)
    path = tmp_path / "h.sqlite"
    w = HistoryWriter(WindowHistory(path, bridge))
    for i in range(30):
        f = hurt * (1 + rng.normal(0, 5e-4, 4))
        sh = sh0 + rng.normal(0, 3e-3, sh0.shape)
        sh[:, 3] = np.nan if i % 5 == 0 else sh[:, 3]       # mode 4 missed now and then
        est = live.window(600.0 * i, 600.0 * (i + 1), f, bare, shapes=sh, positions_m=x)
        assert w.write(600.0 * i, 600.0 * (i + 1), math.nan, f, f, bare, f, None, est,
                       sh, x) == ""
    w.history.close()
    table = read_history(path)
    assert table.shape_positions_m[0] == x and table.shapes[0].shape == (4, 4)
    assert np.all(np.isnan(table.shapes[0][:, 3])) and np.all(np.isfinite(table.shapes[1]))
    fresh = MeasurementState(_settings(bridge, 4))
    fresh.resume(table)
    got, want = fresh.span_estimate, live.last
    assert want.attribution == "span" and want.spans == (0,), want.text
    assert got.spans == want.spans
    assert got.change_percent == pytest.approx(want.change_percent, abs=1e-9)
    assert got.std_percent == pytest.approx(want.std_percent, abs=1e-9)
    assert fresh.spans.basis is not None and fresh.spans.basis.positions_m == x


def test_a_history_written_before_shapes_were_kept_reads_and_takes_them_on(tmp_path):
    # A file without the shapes table (as every history before them): read as one without
    # shapes, appended to unchanged in its rows, and the table made with the first shape.
    path = tmp_path / "old.sqlite"
    bridge = Bridge((20.0,), 1e10, 1e4)
    h = WindowHistory(path, bridge)
    rec = WindowRecord(0, 600_000_000_000, 10.0, "STALE", "", (4.0,), (4.0,), (4.0,), (4.0,),
                       (math.nan,), (math.nan,), ("STALE",))
    assert h.append(rec)
    h.close()
    con = sqlite3.connect(path)
    assert con.execute("SELECT name FROM sqlite_master WHERE name = 'shapes'").fetchone() is None
    con.close()
    t = read_history(path)
    assert t.shapes == (None,) and t.shape_positions_m == ((),)
    h = WindowHistory(path, bridge)
    assert h.append(WindowRecord(600_000_000_000, 1_200_000_000_000, 10.0, "STALE", "",
                                 (4.0,), (4.0,), (4.0,), (4.0,), (math.nan,), (math.nan,),
                                 ("STALE",), shapes=((1.0, 0.5),), positions_m=(5.0, 10.0)))
    h.close()
    t = read_history(path)
    assert t.shapes[0] is None and t.shapes[1].tolist() == [[1.0], [0.5]]
    assert t.shape_positions_m[1] == (5.0, 10.0) and t.frequency_hz[:, 0].tolist() == [4.0, 4.0]


def test_a_baseline_fitted_from_a_history_keeps_the_healthy_shapes_the_locator_judges(
        tmp_path):
    # The model's span 0 is 4 % stiffer than the bridge's (a model error, not damage): the
    # bridge's healthy shapes at the sensors sit off the model's as a loss of span 0 would
    # tilt them, by up to 2.5 %. A baseline fitted from a history of healthy windows keeps
    # their shapes; the locator judging shapes against them names nothing, while against the
    # model it sees a shift no one span explains (the frequencies, the baseline's, say no
    # span changed).
    from dataclasses import replace
    from bridge_modal import solve
    from bridge_modal.core.model import Scenario
    from bridge_modal.core.results import deflections_at
    from bridge_modal.monitoring.locator import SpanTracker, bare_shape_basis
    from bridge_modal.workflows.baseline_file import load_baseline
    x = (12.5, 33.0, 47.0, 67.5)
    ei = list(BRIDGE.flexural_rigidity)
    ei[0] *= 0.96
    r = solve(Scenario(Bridge(BRIDGE.spans, tuple(ei), BRIDGE.mass_per_length)), modes=4,
              n_samples=801)
    real, sh0 = np.array(r.frequencies_hz[:4]), deflections_at(r.modes[:4], x)
    bare = np.array(solve(Scenario(BRIDGE), modes=4).frequencies_hz)
    rng = np.random.default_rng(21)

    def window():
        return real * (1 + rng.normal(0, 5e-4, 4)), sh0 + rng.normal(0, 3e-3, sh0.shape)

    path = tmp_path / "h.sqlite"
    w = HistoryWriter(WindowHistory(path, BRIDGE))
    for i in range(40):
        f, sh = window()
        assert w.write(600.0 * i, 600.0 * (i + 1), math.nan, f, f, bare, f, None, None,
                       sh, x) == ""
    w.history.close()
    out = subprocess.run([str(CLI), "baseline", "fit", str(path), "--model", "mean", "--out",
                          str(tmp_path / "b.json")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "shape reference: 40 windows at sensors 12.5,33,47,67.5 m, 12 coordinates" \
        in out.stdout, out.stdout
    b = load_baseline(tmp_path / "b.json")
    ref = b.shape_reference
    assert ref is not None and ref.positions_m == x and ref.windows == (40,) * 12
    # Its coordinates are the bridge's exact shapes read in the model's basis.
    truth = bare_shape_basis(BRIDGE, 4, x).coordinates(sh0)
    assert np.max(np.abs(truth)) > 5e-3                   # the model error shows
    assert ref.mean == pytest.approx(truth, abs=3e-3)
    assert np.all(np.abs(ref.mean - truth) <= 4 * ref.std)
    expected = b.expected()
    calls = {}
    for name, base in (("reference", b), ("model", replace(b, shape_reference=None))):
        tr = SpanTracker(BRIDGE, 4)
        rng = np.random.default_rng(22)
        for i in range(30):
            f, sh = window()
            est = tr.window(1e6 + 600.0 * i, 1e6 + 600.0 * (i + 1), f, bare, base, expected,
                            sh, x)
        st = {kv["key"]: kv["value"] for kv in tr.status("m")["values"]}
        calls[name] = (est.attribution, est.spans, st["shapes"])
    assert calls["model"][0] == "pattern", calls
    assert calls["reference"][0] == "none", calls
    assert "against the baseline's healthy shapes (40 windows)" in calls["reference"][2]
    assert calls["model"][2].endswith("against the model")


def test_a_shape_reference_round_trips_and_a_malformed_one_names_its_field(tmp_path):
    from dataclasses import replace
    from bridge_modal.monitoring.baseline import (ShapeReference, TrainingSet,
                                                  baseline_from_dict, fit_baseline)
    from bridge_modal.workflows.baseline_file import load_baseline, write_baseline
    rng = np.random.default_rng(3)
    b = fit_baseline(TrainingSet.of(600.0 * np.arange(1, 41), 4.2 * (1 + rng.normal(
        0, 1e-3, (40, 2))), None, [1, 2]), "mean")
    ref = ShapeReference((5.0, 10.0, 15.0), 2, np.array([1e-3, math.nan, -2e-3, 4e-4]),
                         np.array([1e-4, math.nan, 2e-4, 1e-4]), (40, 0, 40, 39))
    write_baseline(tmp_path / "b.json", replace(b, shape_reference=ref))
    got = load_baseline(tmp_path / "b.json").shape_reference
    assert got is not None and got.positions_m == ref.positions_m and got.windows == ref.windows
    np.testing.assert_array_equal(got.mean, ref.mean)
    np.testing.assert_array_equal(got.std, ref.std)
    d = json.loads((tmp_path / "b.json").read_text())["baseline"]
    d["shape_reference"]["std"][0] = -1.0
    with pytest.raises(BridgeModalError, match=r"shape_reference\.std"):
        baseline_from_dict(d)
    d["shape_reference"]["mean"] = [0.0]
    with pytest.raises(BridgeModalError, match=r"shape_reference\.mean: expected 4 numbers"):
        baseline_from_dict(d)
    del d["shape_reference"]                      # a file from before: no reference
    assert baseline_from_dict(d).shape_reference is None
