"""Scenario files on disk: YAML and JSON by extension, the bundled examples, round trips."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import bridge_modal
from bridge_modal import BridgeModalError
from bridge_modal.io.scenario import load_scenario, scenario_to_mapping
from conftest import ROOT

EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_examples_load_and_solve(path):
    sc = bridge_modal.load_scenario(path)
    r = bridge_modal.solve(sc, modes=6)
    assert r.count_verified and len(r.modes) == 6


def test_yaml_exponents_without_sign(tmp_path: Path):
    p = tmp_path / "s.yaml"
    p.write_text("bridge:\n  spans: [20, 20]\n  flexural_rigidity: 7.8329e10\n"
                 "  mass_per_length: 2.0e4\n")
    sc = load_scenario(p)
    assert sc.bridge.flexural_rigidity == (7.8329e10, 7.8329e10)


def test_json_and_yaml_give_the_same_scenario(tmp_path: Path):
    sc = load_scenario(ROOT / "examples" / "three_span_two_vehicles.yaml")
    p = tmp_path / "s.json"
    p.write_text(json.dumps(scenario_to_mapping(sc)))
    again = load_scenario(p)
    assert again == sc
    np.testing.assert_array_equal(bridge_modal.solve(again, modes=5).omegas_rad_s,
                                  bridge_modal.solve(sc, modes=5).omegas_rad_s)


@pytest.mark.parametrize("name, text, needle", [
    ("s.txt", "", "unknown file type '.txt'"),
    ("s.yaml", "bridge: [1, 2", "not valid YAML"),
    ("s.json", "{", "not valid JSON"),
    ("s.yaml", "bridge:\n  spans: [10]\n  flexural_rigidity: 0\n  mass_per_length: 1\n",
     "bridge.flexural_rigidity: must be > 0, got 0"),
])
def test_file_errors_name_the_file_and_field(tmp_path: Path, name, text, needle):
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(BridgeModalError) as err:
        load_scenario(p)
    assert needle in str(err.value) and str(p) in str(err.value)


def test_missing_file(tmp_path: Path):
    with pytest.raises(BridgeModalError, match="no such file"):
        load_scenario(tmp_path / "none.yaml")
