"""msg_schemas/: what is committed equals what the generator makes from the installed .msg and
.json files, and every schema is one mcap_ros2 and rosbags can parse."""

from __future__ import annotations

import pytest

from bridge_modal.io import schemas
from conftest import ROOT

pytest.importorskip("rclpy")          # the installed .msg files come with the ROS wheels


def test_committed_schemas_equal_the_generated_ones(tmp_path):
    written = schemas.generate(tmp_path)
    committed = ROOT / "msg_schemas"
    assert {p.relative_to(tmp_path) for p in written} == \
        {p.relative_to(committed) for p in committed.rglob("*") if p.is_file()}
    for p in written:
        assert p.read_text() == (committed / p.relative_to(tmp_path)).read_text(), p.name


def test_schema_text_has_every_nested_type_once_in_rosbag2_order():
    text = schemas.schema_text("diagnostic_msgs/msg/DiagnosticArray")
    headers = [line for line in text.splitlines() if line.startswith("MSG: ")]
    # Depth-first pre-order, each message's dependencies sorted.
    assert headers == ["MSG: diagnostic_msgs/DiagnosticStatus", "MSG: diagnostic_msgs/KeyValue",
                       "MSG: std_msgs/Header", "MSG: builtin_interfaces/Time"]
    assert text.count("=" * 80 + "\n") == 4
    # The root text is the installed file as it is, comments included.
    import sys
    from pathlib import Path
    root = (Path(sys.prefix) / "share/diagnostic_msgs/msg/DiagnosticArray.msg").read_text()
    assert text.startswith(root)


@pytest.mark.parametrize("type_name", schemas.TYPES)
def test_every_schema_parses_in_independent_readers(type_name):
    from mcap_ros2._dynamic import generate_dynamic
    from rosbags.typesys import get_types_from_msg
    text = schemas.schema_text(type_name)
    assert type_name in generate_dynamic(type_name, text)
    # rosbags parses the root definition; nested ones are the sections after the delimiters.
    root = text.split("\n" + "=" * 80 + "\n")[0]
    assert type_name in get_types_from_msg(root, type_name)
    assert schemas.type_hash(type_name).startswith("RIHS01_")
    assert schemas.type_hash(type_name) == schemas.installed_type_hash(type_name)
