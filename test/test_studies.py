"""The paper's studies as commands: each on the example files exits 0, prints values equal to
the solver's, writes a non-empty PNG; Table 4 and the VIINF signs as the paper states."""

from __future__ import annotations

import csv
import math
from dataclasses import replace

import numpy as np
import pytest

from bridge_modal import load_scenario, rigid_ground_frequencies, solve
from bridge_modal.cli import main
from bridge_modal.core.model import Scenario
from conftest import ROOT

EX = ROOT / "examples"
TABLE3, TABLE4 = EX / "paper_vehicles_table3.yaml", EX / "paper_vehicles_table4.yaml"


def _png(path) -> None:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5_000


def _rows(text: str, first: str) -> list[list[str]]:
    return [line.split() for line in text.splitlines() if line.split()[:1] == [first]
            or (line.strip() and line.split()[0].startswith(first))]


def test_vehicle_frequencies_table4_consistent_set(capsys, tmp_path):
    assert main(["vehicle-frequencies", str(TABLE4), "--plot", str(tmp_path / "v.png")]) == 0
    out = capsys.readouterr().out
    _png(tmp_path / "v.png")
    printed = {r[0]: [float(x) for x in r[1:5]] for r in _rows(out, "vehicle-")}
    sc = load_scenario(TABLE4)
    for v in sc.vehicles:             # the table is the solver's
        assert printed[v.id] == pytest.approx(np.sort(rigid_ground_frequencies(v)), abs=6e-4)
    # Oracles: validation-anchors.md section 4 (vehicles 1-2) and the paper's Table 4 as
    # printed (vehicles 3-4, with m_b = 5.0e3 kg, I_b = 4.0e4 kg·m²), to 4 significant figures.
    want = {"vehicle-1": [23.760, 29.034, 180.514, 181.356],
            "vehicle-2": [28.897, 35.312, 219.542, 220.567],
            "vehicle-3": [304.23, 413.12, 1200.3, 1250.1],
            "vehicle-4": [96.20, 130.63, 379.57, 395.34]}
    for vid, w in want.items():
        for got, ref in zip(printed[vid], w):
            assert float(f"{got:.4g}") == float(f"{ref:.4g}"), (vid, got, ref)


def test_vehicle_frequencies_table3_as_printed(capsys):
    assert main(["vehicle-frequencies", str(TABLE3), "--json"]) == 0
    import json
    data = json.loads(capsys.readouterr().out)
    v1 = next(v for v in data["vehicles"] if v["id"] == "vehicle-1")
    # validation-anchors.md section 4: the Table 3 values as printed.
    assert v1["omega_rad_s"] == pytest.approx([25.293, 36.036, 180.738, 182.793], abs=6e-4)
    assert data["bridge_first_rad_s"] == pytest.approx(48.83, abs=5e-3)


def test_modes_command_table_and_plot(capsys, tmp_path):
    sc = load_scenario(EX / "two_span_paper.yaml")
    assert main(["modes", str(EX / "two_span_paper.yaml"), "--modes", "3",
                 "--plot", str(tmp_path / "m.png")]) == 0
    _png(tmp_path / "m.png")
    rows = [r for r in (line.split() for line in capsys.readouterr().out.splitlines())
            if len(r) == 6 and r[0].isdigit()]
    bare = solve(Scenario(sc.bridge), modes=3).omegas_rad_s
    loaded = solve(sc, max_frequency_hz=40.0)
    lb = np.array([m.omega_rad_s for m in loaded.bridge_modes])[:3]
    assert [float(r[1]) for r in rows] == pytest.approx(bare, abs=6e-5)
    assert [float(r[2]) for r in rows] == pytest.approx(lb, abs=6e-5)
    assert float(rows[0][1]) == pytest.approx(48.83, abs=5e-3)     # the paper's bare value


def test_sweep_csv_equals_direct_solves_and_jobs_agree(tmp_path, capsys):
    common = ["sweep", str(TABLE4), "--vehicle", "vehicle-1", "--vehicle", "vehicle-3",
              "--from", "0", "--to", "36", "--step", "4"]
    assert main(common + ["--csv", str(tmp_path / "a.csv"), "--plot",
                          str(tmp_path / "a.png")]) == 0
    assert main(common + ["--jobs", "2", "--csv", str(tmp_path / "b.csv")]) == 0
    assert (tmp_path / "a.csv").read_text() == (tmp_path / "b.csv").read_text()
    _png(tmp_path / "a.png")
    rows = list(csv.DictReader(open(tmp_path / "a.csv")))
    assert len(rows) == 2 * 10
    sc = load_scenario(TABLE4)
    w0 = solve(Scenario(sc.bridge), modes=1).omegas_rad_s[0]
    # Vehicles not named stay where they are (vehicles 2 and 4 at 8 m), the named ones are
    # alternatives.
    background = tuple(v for v in sc.vehicles if v.id in ("vehicle-2", "vehicle-4"))
    for r in rows[::3]:
        v = next(v for v in sc.vehicles if v.id == r["vehicle"]).moved_to(float(r["x_m"]))
        direct = solve(Scenario(sc.bridge, background + (v,)), max_frequency_hz=12.0)
        w = direct.bridge_modes[0].omega_rad_s
        assert float(r["omega_rad_s"]) == pytest.approx(w, rel=1e-9)
        assert float(r["viinf_percent"]) == pytest.approx((w - w0) / w0 * 100, rel=1e-6)


def test_viinf_signs_for_vehicles_1_to_4_as_the_paper_states(capsys, tmp_path):
    """Sect. 5.2.3: vehicles 1 and 2 (nearest own frequency below ω₀¹) raise the first
    frequency, vehicles 3 and 4 (nearest above) lower it; the effect is largest near mid-span."""
    for table in (TABLE4, TABLE3):
        path = tmp_path / f"{table.stem}.csv"
        assert main(["sweep", str(table), *sum((["--vehicle", f"vehicle-{i}"]
                                                for i in range(1, 5)), []),
                     "--from", "0", "--to", "36", "--step", "1", "--csv", str(path)]) == 0
        rows = list(csv.DictReader(open(path)))
        for i, sign in ((1, 1), (2, 1), (3, -1), (4, -1)):
            pts = [(float(r["x_m"]), float(r["viinf_percent"])) for r in rows
                   if r["vehicle"] == f"vehicle-{i}"]
            assert all(sign * v > 0 for _, v in pts), (table.name, i)
            x_peak = max(pts, key=lambda p: abs(p[1]))[0]
            # Vehicle centre (wheel 1 + 2 m) within 2.5 m of a mid-span (10 m or 30 m).
            assert min(abs(x_peak + 2 - 10), abs(x_peak + 2 - 30)) <= 2.5, (table.name, i)
    capsys.readouterr()


@pytest.mark.parametrize("args, needle", [
    (["sweep", str(TABLE4), "--vehicle", "nope", "--from", "0", "--to", "1", "--step", "1"],
     "no vehicle 'nope'"),
    (["sweep", str(TABLE4), "--vehicle", "vehicle-1", "--from", "0", "--to", "1", "--step",
      "0"], "--step: must be > 0"),
    (["sweep", str(TABLE4), "--vehicle", "vehicle-1", "--from", "5", "--to", "1", "--step",
      "1"], "--to: must be ≥ --from"),
    (["vehicle-frequencies", str(EX / "missing.yaml")], "missing.yaml"),
])
def test_study_errors_are_one_line(args, needle, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def test_more_vehicles_move_the_first_frequency_more():
    """Sect. 5.2.2: the influence grows with the number of vehicles (Table 2's trend)."""
    sc = load_scenario(EX / "three_span_paper.yaml")
    truck = sc.vehicles[0]
    w0 = solve(Scenario(sc.bridge), modes=1).omegas_rad_s[0]
    shifts = []
    for xs in ((10.5,), (10.5, 65.5), (10.5, 38.0, 65.5)):
        trucks = tuple(replace(truck, id=f"t{i}", x=x) for i, x in enumerate(xs))
        r = solve(Scenario(sc.bridge, trucks), max_frequency_hz=6.0)
        shifts.append(abs(r.bridge_modes[0].omega_rad_s - w0))
    assert shifts[0] < shifts[1] < shifts[2]
    assert not math.isnan(shifts[0])


def test_paper_fe_procedure_converges_from_above_to_the_full_mesh():
    """Eqs. 58–60: the bridge reduced to n bare modes is a Rayleigh–Ritz reduction of the full
    80-element model — frequencies above it, falling with n, equal to it with every mode."""
    from bridge_modal.core.fe import FEModel, modal_reduced_fe
    from bridge_modal.core.layout import build_layout
    import scipy.linalg
    sc = load_scenario(TABLE3)
    s = Scenario(sc.bridge, (sc.vehicles[0].moved_to(8.0),))
    fe = FEModel(build_layout(s), 0.5)
    full = np.sqrt(scipy.linalg.eigh(fe.K.toarray(), fe.M.toarray(), eigvals_only=True))[:6]
    exact = solve(s, modes=6).omegas_rad_s
    assert np.all(full >= exact * (1 - 1e-12)) and np.allclose(full, exact, rtol=1e-6)
    prev = None
    for n in (2, 4, 8, 16, 159):
        w = modal_reduced_fe(s, n)[:6]
        assert np.all(w >= full * (1 - 1e-10))
        if prev is not None:
            assert np.all(w <= prev * (1 + 1e-10))
        prev = w
    # Equal to rounding: 1e-8, since multithreaded BLAS orders the sums of the 159-mode
    # reduction differently (6e-10 apart with 2 threads, 0 with 1).
    assert np.allclose(prev, full, rtol=1e-8)
