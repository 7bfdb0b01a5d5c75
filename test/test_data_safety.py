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


def chunked_copy(src, dst, per_chunk: int) -> int:
    """``src`` rewritten with a chunk closed after every ``per_chunk`` messages (as the
    recorder's flushes do); returns the message count."""
    from bridge_modal.io.bag import read_bag
    n = 0
    with BagWriter(dst) as w:
        for m in read_bag(src, decode=False):
            if n and n % per_chunk == 0:
                w.flush()
            if m.topic not in w._channels:
                w.add_topic(m.topic, m.type_name, m.qos)
            w.write_cdr(m.topic, m.data, m.log_time_ns)
            n += 1
    return n


def test_replay_and_report_go_on_past_a_corrupted_chunk(tmp_path):
    # Chunk 3 (messages 450…599) garbled: those 150 messages are lost, one warning names the
    # chunk, and every layout before it is predicted exactly as from the intact file.
    from mcap.reader import make_reader
    from bridge_modal.workflows.node_config import load_monitor_settings
    from bridge_modal.replay import replay
    good, bad = tmp_path / "good.mcap", tmp_path / "bad.mcap"
    total = chunked_copy(ROOT / "bags" / "2_mixed_three_span.mcap", good, 150)
    with open(good, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    assert len(chunks) == -(-total // 150)
    hit = chunks[3]
    data = bytearray(good.read_bytes())
    middle = hit.chunk_start_offset + hit.chunk_length // 2
    for k in range(middle, middle + 64):
        data[k] ^= 0x5A
    bad.write_bytes(bytes(data))

    settings = load_monitor_settings(ROOT / "config" / "three_span_paper.yaml")
    whole, hurt = replay(good, settings), replay(bad, settings)
    assert hurt.messages == whole.messages - 150
    assert len(hurt.damaged) == 1 and f"chunk at byte {hit.chunk_start_offset}" in hurt.damaged[0]
    before = [p for p in whole.predictions if p[0] * 1e9 < hit.message_start_time]
    assert before and hurt.predictions[:len(before)] == before
    assert len(hurt.predictions) > len(before)         # and it went on after the damage

    r = cli("replay", str(bad), "--config", str(ROOT / "config" / "three_span_paper.yaml"),
            "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "replayed the rest" in warnings[0], r.stderr
    assert "Traceback" not in r.stderr

    # The node's outputs (what `report` reads), chunked and garbled the same way.
    outputs, bad_out = tmp_path / "outputs.mcap", tmp_path / "bad_outputs.mcap"
    chunked_copy(tmp_path / "o" / "outputs.mcap", outputs, 40)
    with open(outputs, "rb") as f:
        hit = make_reader(f).get_summary().chunk_indexes[1]
    data = bytearray(outputs.read_bytes())
    middle = hit.chunk_start_offset + hit.chunk_length // 2
    for k in range(middle, middle + 64):
        data[k] ^= 0x5A
    bad_out.write_bytes(bytes(data))
    r = cli("report", str(bad_out))
    assert r.returncode == 0, r.stderr
    warnings = [line for line in r.stderr.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "reported the rest" in warnings[0], r.stderr


def test_a_missing_params_file_is_one_line():
    r = subprocess.run([os.path.dirname(sys.executable) + "/modal_monitor", "--ros-args",
                        "--params-file", "/no/such/params.yaml"], capture_output=True,
                       text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert r.returncode == 1
    assert r.stderr == "modal_monitor: error: --params-file: no such file " \
                       "'/no/such/params.yaml'\n"


def test_files_a_command_did_not_make_are_never_written_over(tmp_path):
    # Each output a command is asked for already holds someone's file: refused, in one line,
    # before any work, the file byte for byte as it was; --overwrite replaces it.
    bag = ROOT / "bags" / "1_truck_two_span.mcap"
    cfg = str(ROOT / "config" / "two_span_paper.yaml")
    theirs = b"someone's data\n"
    fresh = tmp_path / "fresh"
    assert cli("replay", str(bag), "--config", cfg, "--out", str(fresh)).returncode == 0
    folder = tmp_path / "replayed"
    folder.mkdir()
    cases = [
        (["replay", str(bag), "--config", cfg, "--out", str(folder)], folder / "plot.png"),
        (["report", str(fresh / "outputs.mcap"), "--csv", str(tmp_path / "r.csv")],
         tmp_path / "r.csv"),
        (["modes", str(ROOT / "examples" / "two_span_paper.yaml"), "--plot",
          str(tmp_path / "m.png")], tmp_path / "m.png"),
    ]
    for args, target in cases:
        target.write_bytes(theirs)
        r = cli(*args)
        one_line_error(r, "exists", "--overwrite")
        assert target.read_bytes() == theirs
        r = cli(*args, "--overwrite")
        assert r.returncode == 0, r.stderr
        assert target.read_bytes() != theirs
