"""The digital twin: a time-domain simulation of the bridge under traffic, independent of the
exact frequency-domain solver (numpy/scipy only, no ROS, no MCAP).

Where each part lives:

* ``run.py``         — the run file: bridge, vehicles, sensors, environment, validation
* ``traffic.py``     — random arrivals of vehicle classes
* ``environment.py`` — temperature T(t) and EI(T); damage as an EI loss over a stretch
* ``deck.py``        — Hermite beam elements reduced to the bare deck's modes
* ``excitation.py``  — ISO 8608 road roughness, band-limited ambient load
* ``vbi.py``         — the coupled vehicle–bridge equations and Newmark's method
* ``simulate.py``    — a whole run and the sensors' digitiser

Use::

    from bridge_modal import twin
    run = twin.load_run("examples/twin/three_span.yaml")
    resp = twin.simulate(run)
    resp.t_s, resp.sensor_names, resp.acceleration_m_s2, resp.deflection_m
"""

from __future__ import annotations

from bridge_modal.twin.run import TwinRun, TwinVehicle, load_run, run_from_mapping
from bridge_modal.twin.simulate import TwinResponse, simulate

__all__ = ["TwinResponse", "TwinRun", "TwinVehicle", "load_run", "run_from_mapping",
           "simulate"]
