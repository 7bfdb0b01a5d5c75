"""The pure numerical core of bridge_modal: numpy and scipy only (a test enforces it).

Where each part of the paper lives:

* ``model.py``       — the bridge and the half-car (Sect. 2, Fig. 1, Table 3)
* ``layout.py``      — sections cut at supports and wheels (Sect. 2, Appendix A)
* ``section.py``     — a section's exact solution, Eq. (3), as a dynamic stiffness
* ``vehicle.py``     — the half-car's equations, Eqs. (4)–(5), (25)–(28); Table 4
* ``assembly.py``    — assembly of the whole system (Sect. 4, Eq. 56)
* ``counting.py``    — Wittrick–Williams count and the characteristic function (Eq. 57)
* ``spectrum.py``    — every root below a limit (replaces the half-interval scan)
* ``mode_shapes.py`` — mode shapes from the null vector (Sect. 4) and energy fractions
* ``exact.py``       — the exact solver
* ``fe.py``          — the FE cross-check (Sect. 5.2.1, Eqs. 58–60, without modal truncation)
* ``indices.py``     — VIINF (Eq. 61) and traffic compensation
"""
