"""Nothing of the user's is lost: no file is written over, unreadable input is one line."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from bridge_modal.io.bag import BagWriter
from conftest import ROOT


def cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "bridge_modal", *args], capture_output=True,
                          text=True, cwd=ROOT, timeout=120)


def small_bag(path):
    with BagWriter(path) as w:
        w.add_topic("/modal/measured_frequencies", "std_msgs/msg/Float64MultiArray")
        for i in range(5):
            w.write("/modal/measured_frequencies", {"layout": {"dim": [], "data_offset": 0},
                                                    "data": [float(i)]}, 10**9 + i)


def one_line_error(r: subprocess.CompletedProcess, *words: str) -> None:
    assert r.returncode == 2, r.stderr
    assert r.stderr.startswith("bridge-modal: error: ") and r.stderr.count("\n") == 1, r.stderr
    for w in words:
        assert w in r.stderr, (w, r.stderr)


def test_recover_refuses_to_write_over_its_input_also_through_a_link(tmp_path):
    src = tmp_path / "night.mcap"
    small_bag(src)
    before = src.read_bytes()
    one_line_error(cli("recover", str(src), str(src)), "is the input itself")
    link = tmp_path / "link.mcap"
    link.symlink_to(src)
    one_line_error(cli("recover", str(src), str(link)), "is the input itself")
    assert src.read_bytes() == before


def test_recover_never_replaces_another_file_and_creates_a_missing_folder(tmp_path):
    src = tmp_path / "in.mcap"
    small_bag(src)
    other = tmp_path / "other.mcap"
    other.write_bytes(b"keep me")
    one_line_error(cli("recover", str(src), str(other)), "exists")
    assert other.read_bytes() == b"keep me"
    out = tmp_path / "new" / "dir" / "ok.mcap"
    r = cli("recover", str(src), str(out))
    assert r.returncode == 0, r.stderr
    assert out.read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert sorted(os.listdir(out.parent)) == ["ok.mcap"]            # no partial file left


def test_a_recording_is_never_written_over(tmp_path):
    pytest.importorskip("rclpy")
    existing = tmp_path / "yesterday.mcap"
    existing.write_bytes(b"yesterday's recording")
    r = subprocess.run([str(os.path.dirname(sys.executable) + "/modal_monitor"), "--ros-args",
                        "--params-file", str(ROOT / "config" / "three_span_paper.yaml"),
                        "-p", f"record_path:={existing}"], capture_output=True, text=True,
                       cwd=ROOT, timeout=60, stdin=subprocess.DEVNULL)
    assert r.returncode == 1
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "exists" in lines[0] and "record_path" in lines[0], r.stderr
    assert existing.read_bytes() == b"yesterday's recording"


def test_non_utf8_and_absurdly_nested_files_are_one_line(tmp_path):
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("description: pont à Zürich\n".encode("latin-1"))
    one_line_error(cli("solve", str(latin)), "not UTF-8", "latin.yaml")
    deep = tmp_path / "deep.yaml"
    deep.write_text("bridge: " + "[" * 5000 + "]" * 5000 + "\n")
    r = cli("solve", str(deep))
    one_line_error(r, "deep.yaml")
    run = tmp_path / "run.yaml"
    run.write_bytes("bridge: {spans: [10.0]}\n# \xe9\n".encode("latin-1"))
    one_line_error(cli("simulate", str(run), "--out", str(tmp_path / "o")), "not UTF-8")


def test_a_corrupted_bag_is_one_line_for_replay_and_report(tmp_path):
    bad = tmp_path / "bad.mcap"
    data = bytearray((ROOT / "bags" / "2_mixed_three_span.mcap").read_bytes())
    for k in range(len(data) // 2, len(data) // 2 + 64):       # inside a compressed chunk
        data[k] ^= 0x5A
    bad.write_bytes(bytes(data))
    one_line_error(cli("replay", str(bad), "--config",
                       str(ROOT / "config" / "three_span_paper.yaml"), "--out",
                       str(tmp_path / "o")), "bad.mcap")
    one_line_error(cli("report", str(bad)), "bad.mcap")


def test_a_missing_params_file_is_one_line():
    r = subprocess.run([os.path.dirname(sys.executable) + "/modal_monitor", "--ros-args",
                        "--params-file", "/no/such/params.yaml"], capture_output=True,
                       text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert r.returncode == 1
    assert r.stderr == "modal_monitor: error: --params-file: no such file " \
                       "'/no/such/params.yaml'\n"
