"""Operational modal analysis: natural frequencies, damping and shapes from ambient response
(numpy/scipy only, no ROS, no MCAP).

* ``ssi.py``      — covariance-driven stochastic subspace identification over model orders
* ``shapes.py``   — MAC, MPC, real shapes
* ``identify.py`` — the automated pipeline: stabilisation, clustering, batch-means uncertainty

Use::

    from bridge_modal import oma
    modes = oma.identify(acc, sample_rate_hz=50.0, f_max_hz=20.0)   # acc: (samples, channels)
    for m in modes:
        print(m.frequency_hz, m.damping_ratio, m.frequency_std_hz, m.mpc)
"""

from __future__ import annotations

from bridge_modal.oma.excitation import excitation_profile
from bridge_modal.oma.identify import (Guide, IdentifiedMode, Options, identify,
                                        identify_with_diagram)

__all__ = ["Guide", "IdentifiedMode", "Options", "excitation_profile", "identify",
           "identify_with_diagram"]
