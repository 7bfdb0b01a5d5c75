"""Bad input: one project error type, a message naming the field and the value."""

from __future__ import annotations

import math

import numpy as np

import pytest

from bridge_modal import BridgeModalError, solve
from bridge_modal.core.model import Bridge, Scenario, Vehicle
from bridge_modal.io.scenario import scenario_from_mapping
from conftest import ANCHOR_VEHICLE, half_car


@pytest.mark.parametrize("kwargs, needle", [
    (dict(spans=(), flexural_rigidity=1.0, mass_per_length=1.0), "bridge.spans"),
    (dict(spans=(10.0, -1.0), flexural_rigidity=1.0, mass_per_length=1.0),
     "bridge.spans[1]: must be > 0, got -1.0"),
    (dict(spans=(10.0,), flexural_rigidity=math.nan, mass_per_length=1.0),
     "bridge.flexural_rigidity: must be finite, got nan"),
    (dict(spans=(10.0, 10.0), flexural_rigidity=(1.0, 2.0, 3.0), mass_per_length=1.0),
     "bridge.flexural_rigidity: expected 1 or 2 values (one per span), got 3"),
    (dict(spans=(10.0,), flexural_rigidity=1.0, mass_per_length="heavy"),
     "bridge.mass_per_length: expected a number or a list of numbers, got 'heavy'"),
])
def test_bridge_errors(kwargs, needle):
    with pytest.raises(BridgeModalError) as err:
        Bridge(**kwargs)
    assert needle in str(err.value)


@pytest.mark.parametrize("key, value, needle", [
    ("body_mass", 0.0, "vehicle 'v': body_mass: must be > 0, got 0.0"),
    ("tyre_stiffness_2", -5.0, "vehicle 'v': tyre_stiffness_2: must be > 0, got -5.0"),
    ("cg_fraction", 1.0, "vehicle 'v': cg_fraction: must lie in (0, 1), got 1.0"),
    ("wheelbase", math.inf, "vehicle 'v': wheelbase: must be finite, got inf"),
    ("x", "far", "vehicle 'v': x: expected a number, got 'far'"),
    ("wheel_mass_1", True, "vehicle 'v': wheel_mass_1: expected a number, got True"),
])
def test_vehicle_errors(key, value, needle):
    params = dict(ANCHOR_VEHICLE, x=1.0)
    params[key] = value
    with pytest.raises(BridgeModalError) as err:
        Vehicle(id="v", **params)
    assert needle in str(err.value)


def test_duplicate_ids():
    with pytest.raises(BridgeModalError, match="duplicate id 'a'"):
        Scenario(Bridge((10.0,), 1.0, 1.0), (half_car("a", 1.0), half_car("a", 2.0)))


@pytest.mark.parametrize("data, needle", [
    ({"bridge": {"spans": [10], "flexural_rigidity": 1, "mass_per_length": 1, "EI": 2}},
     "bridge: unknown key 'EI'"),
    ({"bridge": {"spans": [10], "flexural_rigidity": 1}}, "bridge: missing key 'mass_per_length'"),
    ({"bridge": {"spans": [10], "flexural_rigidity": 1e10, "mass_per_length": 1e4},
      "vehicles": [{"id": "a"}]}, "vehicles[0]: missing key 'x'"),
    ({"bridge": {"spans": [10], "flexural_rigidity": 1e10, "mass_per_length": 1e4},
      "vehicles": {"id": "a"}}, "vehicles: expected a list, got dict"),
    ({"bridges": {}}, "scenario: unknown key 'bridges'"),
    ([1, 2], "scenario: expected a mapping, got list"),
])
def test_scenario_mapping_errors(data, needle):
    with pytest.raises(BridgeModalError) as err:
        scenario_from_mapping(data)
    assert needle in str(err.value)


@pytest.mark.parametrize("kwargs, needle", [
    (dict(modes=0), "modes: expected a positive integer, got 0"),
    (dict(modes=2.5), "modes: expected a positive integer, got 2.5"),
    (dict(modes=3, max_frequency_hz=10.0), "give one of them, not both"),
    (dict(max_frequency_hz=-1.0), "max_frequency_hz: expected a positive number, got -1.0"),
    (dict(modes=3, method="magic"), "method: expected one of exact, fe, got 'magic'"),
    # Beyond the stated limit: one clear error, not an allocation failure (100 000 modes used
    # to try for 74 GiB).
    (dict(modes=100_000), "modes: at most 10000 in one solve, got 100000"),
    (dict(max_frequency_hz=1e7), "max_frequency_hz: 1e+07 Hz holds"),
    (dict(windows_hz=[(1.0, 1e7)]), "windows_hz: they hold"),
])
def test_solve_request_errors(kwargs, needle):
    with pytest.raises(BridgeModalError) as err:
        solve(Scenario(Bridge((10.0,), 1.0, 1.0)), **kwargs)
    assert needle in str(err.value)


# --- extreme but finite values: refused where input enters, with the range -----------------
@pytest.mark.parametrize("bridge, needle", [
    ({"flexural_rigidity": 1e300}, "bridge.flexural_rigidity[0]: 1e+300 is outside"),
    ({"mass_per_length": 1e-300}, "bridge.mass_per_length[0]: 1e-300 is outside"),
    ({"spans": [1e-3]}, "bridge.spans[0]: 0.001 is outside")])
def test_absurd_bridge_values_in_files_are_refused_with_the_range(bridge, needle):
    data = {"bridge": {"spans": [20.0], "flexural_rigidity": 1e10, "mass_per_length": 1e4,
                       **bridge}}
    with pytest.raises(BridgeModalError, match=needle.replace("[", r"\[").replace("]", r"\]")
                       .replace("+", r"\+")):
        scenario_from_mapping(data)


@pytest.mark.parametrize("key, value", [("wheelbase", 1e-9), ("body_mass", 1e-300),
                                        ("tyre_stiffness_1", 1e300)])
def test_absurd_vehicle_values_are_refused_in_files_and_in_announcements(key, value):
    from bridge_modal.monitoring import parse_parameters
    v = dict(id="T", x=3.0, **ANCHOR_VEHICLE)
    v[key] = value
    data = {"bridge": {"spans": [20.0], "flexural_rigidity": 1e10, "mass_per_length": 1e4},
            "vehicles": [v]}
    with pytest.raises(BridgeModalError, match=f"vehicle 'T': {key}: .* is outside the range"):
        scenario_from_mapping(data)
    values = {k: repr(x) for k, x in ANCHOR_VEHICLE.items()}
    values[key] = repr(value)
    with pytest.raises(BridgeModalError, match=f"{key}: .* is outside the range"):
        parse_parameters("T", values, {})


def test_absurd_node_bridge_is_refused_by_name():
    from bridge_modal.monitoring import MonitorSettings
    with pytest.raises(BridgeModalError, match=r"bridge.flexural_rigidity\[0\]: 1e\+300"):
        MonitorSettings({"bridge.spans": [20.0], "bridge.flexural_rigidity": [1e300],
                         "bridge.mass_per_length": [1e4]})


# --- two tiers: what the solver handles (refused outside) and what road vehicles have --------
def _edge_cases():
    from bridge_modal.io.plausible import VEHICLE_LIMITS
    for key, (lo, hi) in VEHICLE_LIMITS.items():
        yield key, lo * 1.0001
        yield key, hi * 0.9999


@pytest.mark.parametrize("key, value", list(_edge_cases()))
def test_a_value_just_inside_each_limit_solves_as_the_independent_fe_does(key, value):
    from bridge_modal.core.fe import solve_fe
    from bridge_modal.io.plausible import UnusualValue
    v = dict(ANCHOR_VEHICLE)
    v[key] = value
    data = {"bridge": {"spans": [25.0, 30.0, 25.0], "flexural_rigidity": 7.9586e10,
                       "mass_per_length": 2.0e4}, "vehicles": [dict(id="T", x=20.0, **v)]}
    with pytest.warns(UnusualValue, match=f"{key}: .* beyond road vehicles"):
        sc = scenario_from_mapping(data)
    exact = solve(sc, max_frequency_hz=30.0)
    fe = solve_fe(sc, max_frequency_hz=30.0)
    assert exact.count_verified
    assert len(exact.frequencies_hz) == len(fe.frequencies_hz)
    assert np.allclose(exact.frequencies_hz, fe.frequencies_hz, rtol=1e-4)


@pytest.mark.parametrize("key, factor", [(k, f) for k in ("wheelbase", "body_mass",
                                                          "tyre_stiffness_1") for f in (0, 1)])
def test_a_value_just_outside_a_limit_is_refused_with_the_limit(key, factor):
    from bridge_modal.io.plausible import VEHICLE_LIMITS
    lo, hi = VEHICLE_LIMITS[key]
    v = dict(id="T", x=3.0, **ANCHOR_VEHICLE)
    v[key] = lo / 1.01 if factor == 0 else hi * 1.01
    data = {"bridge": {"spans": [20.0], "flexural_rigidity": 1e10, "mass_per_length": 1e4},
            "vehicles": [v]}
    with pytest.raises(BridgeModalError, match=f"{key}: .* is outside the range this tool "
                                               "handles"):
        scenario_from_mapping(data)


def test_an_unusual_vehicle_is_solved_with_one_warning_line(tmp_path):
    import subprocess
    import sys
    import yaml
    v = dict(ANCHOR_VEHICLE, wheelbase=70.0, body_pitch_inertia=1400.0 * 70.0 ** 2 / 12)
    path = tmp_path / "long.yaml"
    path.write_text(yaml.safe_dump({"bridge": {"spans": [25.0, 30.0, 25.0],
                                               "flexural_rigidity": 7.9586e10,
                                               "mass_per_length": 2.0e4},
                                    "vehicles": [dict(id="special", x=5.0, **v)]}))
    r = subprocess.run([sys.executable, "-m", "bridge_modal", "solve", str(path), "--json"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stderr.count("\n") == 1 and "wheelbase: 70 is beyond road vehicles" in r.stderr
