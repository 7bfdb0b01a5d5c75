"""Convergence of the twin in time step, mesh and retained modes, on VBI-2D's published sprung-
mass case, and its spectral peaks against the exact solver (tables for docs/twin.md).

    .venv/bin/python bench/twin_convergence.py
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

from test_twin import VBI2D_PEAK_MM, _parked_run, _peak, lorentz_peak, vbi2d_run  # noqa: E402

from bridge_modal import Bridge, Scenario, solve, twin  # noqa: E402


def peak_mm(**over) -> tuple[float, int]:
    run = vbi2d_run(over.pop("dt", 1e-3), over.pop("h", None))
    run.update(over)
    resp = twin.simulate(twin.load_run(run))
    return float(resp.deflection_m[:, 0].min() * 1e3), int(resp.bare_frequencies_hz.size)


def table(title: str, rows: list[tuple[str, float]]) -> None:
    print(title)
    print(f"{'':>18}{'peak (mm)':>12}{'vs VBI-2D':>12}{'change':>11}")
    prev = None
    for label, p in rows:
        change = "" if prev is None else f"{abs(p - prev) / abs(p):.1e}"
        print(f"{label:>18}{p:>12.5f}{(p / VBI2D_PEAK_MM - 1) * 100:>+11.3f}%{change:>11}")
        prev = p
    print()


def main() -> int:
    print(f"VBI-2D sprung mass on a 25 m simply supported beam at 25 m/s: published peak "
          f"mid-span deflection {VBI2D_PEAK_MM} mm (its FE -0.41853 mm)\n")
    table("time step (mesh and modes as shipped)",
          [(f"dt = {dt * 1e3:g} ms", peak_mm(dt=dt)[0]) for dt in (4e-3, 2e-3, 1e-3, 5e-4,
                                                                     2.5e-4)])
    table("mesh (dt = 1 ms)",
          [(f"{n} elements", peak_mm(h=25.0 / n)[0]) for n in (4, 8, 16, 32, 64)])
    rows = []
    for top in (50.0, 200.0, 1000.0, 4000.0):
        p, nb = peak_mm(bridge_modes_up_to_hz=top)
        rows.append((f"{nb} modes", p))
    table("retained deck modes (dt = 1 ms)", rows)

    run = twin.load_run(_parked_run())
    resp = twin.simulate(run)
    scen = Scenario(Bridge(spans=[25.0, 30.0, 25.0], flexural_rigidity=7.9586e10,
                           mass_per_length=2.0e4), tuple(tv.vehicle for tv in run.vehicles))
    exact = [m for m in solve(scen, max_frequency_hz=12.0).modes
             if m.bridge_energy_fraction > 0.3]
    import scipy.signal
    amb = resp.t_s < 1800.0
    f, p = scipy.signal.welch(resp.acceleration_m_s2[amb], fs=50.0, nperseg=2 ** 13,
                              nfft=2 ** 18, axis=0)
    dec = ~amb
    a = resp.acceleration_m_s2[dec] * np.hanning(int(dec.sum()))[:, None]
    spec = np.abs(np.fft.rfft(a, n=2 ** 20, axis=0)) ** 2
    fd = np.fft.rfftfreq(2 ** 20, 1 / 50.0)
    print("three parked vehicles on 25 + 30 + 25 m, ambient 1800 s then free decay 300 s, "
          "damping 0.2 %, 50 Hz")
    print("(ambient: Welch, 164 s segments, Lorentzian fit; decay: Hann FFT of the decay, "
          "divided by √(1 − ζ²))")
    print(f"{'exact (Hz)':>12}{'deck share':>12}{'ambient peak':>14}{'error':>9}"
          f"{'decay peak':>12}{'error':>9}")
    for m in exact:
        pa = lorentz_peak(f, p.sum(axis=1), m.frequency_hz)
        pd = _peak(fd, spec.sum(axis=1), m.frequency_hz) / math.sqrt(1 - 0.002 ** 2)
        print(f"{m.frequency_hz:>12.5f}{m.bridge_energy_fraction:>12.2f}{pa:>14.5f}"
              f"{(pa / m.frequency_hz - 1) * 100:>+8.3f}%{pd:>12.5f}"
              f"{(pd / m.frequency_hz - 1) * 100:>+8.4f}%")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
