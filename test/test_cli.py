"""The installed ``bridge-modal`` command, run as a user would run it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT

EXAMPLE = ROOT / "examples" / "three_span_two_vehicles.yaml"
PLUS_AB = [1.391021, 1.396752, 1.564181, 1.564231, 4.124688, 6.721318, 8.042722, 10.704001]


def run(*args: str) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).parent / "bridge-modal"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "bridge_modal"]
    return subprocess.run(cmd + list(args), capture_output=True, text=True, timeout=120,
                          stdin=subprocess.DEVNULL, cwd=ROOT)


def test_table():
    r = run("solve", str(EXAMPLE), "--modes", "8")
    assert r.returncode == 0, r.stderr
    assert "1.391021" in r.stdout and "complete:" in r.stdout
    assert r.stdout.count("vehicle") >= 4


def test_json_output_matches_the_anchors():
    r = run("solve", str(EXAMPLE), "--modes", "8", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    f = [m["frequency_hz"] for m in out["modes"]]
    np.testing.assert_allclose(f, PLUS_AB, atol=5.01e-7)
    assert set(out["modes"][0]) >= {"omega_rad_s", "frequency_hz", "bridge_energy_fraction",
                                    "kind"}
    assert out["count_verified"] is True
    assert out["vehicles_left_out"] == {}
    assert out["bridge_frequencies_hz"] == [m["frequency_hz"] for m in out["modes"]
                                            if m["kind"] == "bridge"]


def test_max_frequency_and_fe():
    r = run("solve", str(EXAMPLE), "--max-frequency-hz", "9", "--method", "fe", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["method"] == "fe" and len(out["modes"]) == 7


@pytest.mark.parametrize("args, needle", [
    (["solve", "missing.yaml"], "missing.yaml: no such file"),
    (["solve", str(EXAMPLE), "--modes", "-3"], "--modes: expected a positive integer"),
    (["solve", str(EXAMPLE), "--method", "magic"], "invalid choice: 'magic'"),
    (["solve"], "the following arguments are required: scenario"),
])
def test_bad_input_exits_2_with_one_line(args, needle):
    r = run(*args)
    assert r.returncode == 2
    assert r.stdout == ""
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in r.stderr


def test_invalid_value_in_file(tmp_path: Path):
    p = tmp_path / "bad.yaml"
    p.write_text(EXAMPLE.read_text().replace("cg_fraction: 0.5}", "cg_fraction: 1.5}", 1))
    r = run("solve", str(p))
    assert r.returncode == 2
    assert "vehicle 'A': cg_fraction: must lie in (0, 1), got 1.5" in r.stderr


def test_a_reader_that_goes_away_ends_the_command_quietly():
    # `bridge-modal solve … --json | head`: the pipe closes while the command still writes
    # (far more than a pipe buffer's 64 KiB); no BrokenPipe traceback.
    proc = subprocess.Popen([sys.executable, "-m", "bridge_modal", "solve",
                             str(ROOT / "examples" / "three_span_paper.yaml"), "--modes", "3000",
                             "--json"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.read(20)
    proc.stdout.close()
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    assert "Traceback" not in err and "BrokenPipe" not in err
    assert proc.returncode in (0, 141)
