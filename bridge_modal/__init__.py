"""bridge_modal: natural frequencies of a continuous bridge under traffic, exact and complete.

Public API::

    import bridge_modal
    scenario = bridge_modal.load_scenario("examples/three_span.yaml")
    result = bridge_modal.solve(scenario, modes=10)          # or max_frequency_hz=..., method="fe"
    for mode in result.modes:
        print(mode.frequency_hz, mode.bridge_energy_fraction, mode.kind)
"""

from __future__ import annotations

from bridge_modal.core.indices import traffic_compensated, viinf_percent
from bridge_modal.core.model import VEHICLE_PARAMETER_KEYS, Bridge, Scenario, Vehicle
from bridge_modal.core.results import Mode, ModalResult, VehicleAmplitude
from bridge_modal.core.vehicle import rigid_ground_frequencies
from bridge_modal.errors import BridgeModalError
from bridge_modal.io.scenario import load_scenario
from bridge_modal.solver import METHODS, ModalSolver, solve

__all__ = [
    "Bridge", "BridgeModalError", "METHODS", "ModalResult", "ModalSolver", "Mode", "Scenario",
    "VEHICLE_PARAMETER_KEYS", "Vehicle", "VehicleAmplitude", "load_scenario",
    "rigid_ground_frequencies", "solve", "traffic_compensated", "viinf_percent",
]
__version__ = "0.1.0"
