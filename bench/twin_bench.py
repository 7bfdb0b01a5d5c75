"""Twin benchmark: ten minutes of the 25 + 30 + 25 m bridge with 30 vehicles passing, 5 sensors
at 200 Hz, and two baselines in the same run on the same traffic.

    .venv/bin/python bench/twin_bench.py [--minutes 10] [--excerpt-s 20]

(a) twin, compiled: ``bridge_modal.twin.simulate`` as shipped (deck in its bare modes, vehicles
    condensed, Woodbury while few wheels are on the deck, C step loop);
(b) twin, numpy:    the same arithmetic in the numpy reference loop;
(c) full FE:        the textbook method: the whole Hermite mesh in physical coordinates with
                    the vehicles' DOFs, the coupled sparse matrix assembled and LU-factorised
                    at every Newmark step (scipy splu), no modal reduction.

(b) and (c) run on the first ``--excerpt-s`` seconds and are scaled to the full run. (c) is
also the independent check of the modal reduction on moving traffic: the table shows how far
the twin's mid-span deflection and low-passed acceleration are from it (same traffic, no
roughness or ambient so the inputs are identical, undamped). One thread.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.signal  # noqa: E402
import scipy.sparse  # noqa: E402
import scipy.sparse.linalg  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bridge_modal import twin  # noqa: E402
from bridge_modal.core.fe import beam_dofs, hermite_element_matrices  # noqa: E402
from bridge_modal.core.vehicle import vehicle_matrices  # noqa: E402
from bridge_modal.io.scenario import load_vehicle_classes  # noqa: E402
from bridge_modal.twin import vbi  # noqa: E402
from bridge_modal.twin.deck import _mesh  # noqa: E402
from bridge_modal.twin.simulate import _deck_for  # noqa: E402

CLASSES = load_vehicle_classes(ROOT / "config" / "vehicle_classes.yaml")
SENSORS = [8.3, 16.7, 40.0, 62.5, 71.0]


def traffic(n: int, minutes: float, seed: int = 5) -> list[dict]:
    """n vehicles arriving uniformly at random over the run, both directions, mixed classes."""
    rng = np.random.default_rng(seed)
    kinds = ["car"] * 6 + ["van"] * 2 + ["anchor_truck", "paper_truck"]
    out = []
    for i, t in enumerate(np.sort(rng.uniform(0.0, 60.0 * minutes - 10.0, n))):
        kind = kinds[int(rng.integers(len(kinds)))]
        v = float(rng.uniform(12.0, 25.0))
        d = 1 if i % 2 == 0 else -1
        a = CLASSES[kind]["wheelbase"]
        x0 = -30.0 - a - v * t if d > 0 else 80.0 + 30.0 + v * t
        out.append({"id": f"v{i:02d}", "x": x0, "speed_m_s": d * v, "class": kind})
    return out


def run_dict(minutes: float, vehicles: list[dict], **over) -> dict:
    run = dict(bridge=dict(spans=[25.0, 30.0, 25.0], flexural_rigidity=7.9586e10,
                           mass_per_length=2.0e4),
               vehicle_classes=str(ROOT / "config" / "vehicle_classes.yaml"), vehicles=vehicles,
               sensors=[dict(name=f"s{i}", x=x) for i, x in enumerate(SENSORS)],
               duration_s=60.0 * minutes, sample_rate_hz=200.0, damping_ratio=0.015,
               roughness="B", ambient="default", seed=1,
               noise={"acceleration_m_s2_per_sqrt_hz": 2e-5})
    run.update(over)
    return run


def full_fe(run: twin.TwinRun, dt: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Deflection and acceleration at the sensors (every step) by the full-mesh Newmark."""
    bridge = run.bridge
    x, support, span_of = _mesh(bridge, [], h)
    nn = x.size
    w_dof, t_dof, nd = beam_dofs(support)
    nv = len(run.vehicles)
    n = nd + 4 * nv
    Ke, Me = hermite_element_matrices(np.diff(x), np.array(bridge.flexural_rigidity)[span_of],
                                      np.array(bridge.mass_per_length)[span_of])
    ed = np.stack([w_dof[:-1], t_dof[:-1], w_dof[1:], t_dof[1:]], 1)
    r, c = np.repeat(ed, 4, 1), np.tile(ed, (1, 4))
    ok = (r >= 0) & (c >= 0)
    rows, cols, kv, mv = [r[ok]], [c[ok]], [Ke.reshape(-1, 16)[ok]], [Me.reshape(-1, 16)[ok]]
    Kvs, F = [], np.zeros(n)
    for i, tv in enumerate(run.vehicles):
        K6, M6 = vehicle_matrices(tv.vehicle)
        Kvs.append(K6)
        d = nd + 4 * i + np.arange(4)
        rows.append(np.repeat(d, 4)), cols.append(np.tile(d, 4))
        kv.append(K6[2:, 2:].ravel()), mv.append(M6[2:, 2:].ravel())
        p = tv.vehicle
        F[d] = -vbi.GRAVITY_M_S2 * np.array([p.wheel_mass_1, p.wheel_mass_2, p.body_mass, 0.0])
    K0 = scipy.sparse.coo_matrix((np.concatenate(kv), (np.concatenate(rows),
                                                       np.concatenate(cols))), (n, n)).tocsc()
    M = scipy.sparse.coo_matrix((np.concatenate(mv), (np.concatenate(rows),
                                                      np.concatenate(cols))), (n, n)).tocsc()

    def interp(xq: float) -> tuple[np.ndarray, np.ndarray]:
        if xq < 0 or xq > x[-1]:
            return np.zeros(0, int), np.zeros(0)
        e = min(max(np.searchsorted(x, xq, side="right") - 1, 0), nn - 2)
        L = x[e + 1] - x[e]
        s = (xq - x[e]) / L
        N = np.array([1 - 3 * s * s + 2 * s ** 3, L * (s - 2 * s * s + s ** 3),
                      3 * s * s - 2 * s ** 3, L * (s ** 3 - s * s)])
        d = ed[e]
        return d[d >= 0], N[d >= 0]

    def coupling(t: float) -> scipy.sparse.csc_matrix:
        rr, cc, vv = [], [], []
        for i, tv in enumerate(run.vehicles):
            K6 = Kvs[i]
            x1 = float(tv.wheel1_x_m(t))
            yd = nd + 4 * i + np.arange(4)
            for a, xa in enumerate((x1, x1 + tv.vehicle.wheelbase)):
                d, N = interp(xa)
                if d.size == 0:
                    continue
                rr += [np.repeat(d, d.size)]; cc += [np.tile(d, d.size)]
                vv += [K6[a, a] * np.outer(N, N).ravel()]
                cpl = np.outer(N, K6[a, 2:])                      # w_a–y terms, both ways
                rr += [np.repeat(d, 4), np.repeat(yd, d.size)]
                cc += [np.tile(yd, d.size), np.tile(d, 4)]
                vv += [cpl.ravel(), cpl.T.ravel()]
        if not rr:
            return scipy.sparse.csc_matrix((n, n))
        return scipy.sparse.coo_matrix((np.concatenate(vv), (np.concatenate(rr),
                                                             np.concatenate(cc))), (n, n)).tocsc()

    sens = [interp(s.x_m) for s in run.sensors]
    steps = int(round(run.duration_s / dt))
    a0, a4, a1 = 4 / dt ** 2, 4 / dt, 2 / dt
    u = scipy.sparse.linalg.spsolve(K0 + coupling(0.0), F)
    v = np.zeros(n)
    acc = np.zeros(n)
    out_d = np.zeros((steps + 1, len(sens)))
    out_a = np.zeros((steps + 1, len(sens)))
    out_d[0] = [N @ u[d] for d, N in sens]
    for s in range(1, steps + 1):
        A = K0 + coupling(s * dt) + a0 * M
        u1 = scipy.sparse.linalg.splu(A).solve(F + M @ (a0 * u + a4 * v + acc))
        acc = a0 * (u1 - u) - a4 * v - acc
        v = a1 * (u1 - u) - v
        u = u1
        out_d[s] = [N @ u[d] for d, N in sens]
        out_a[s] = [N @ acc[d] for d, N in sens]
    return out_d, out_a


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--vehicles", type=int, default=30)
    ap.add_argument("--excerpt-s", type=float, default=20.0)
    args = ap.parse_args()
    veh = traffic(args.vehicles, args.minutes)
    run = twin.load_run(run_dict(args.minutes, veh))
    t0 = time.perf_counter()
    resp = twin.simulate(run)
    t_c = time.perf_counter() - t0
    assert resp.kernel == "compiled"
    ex = twin.load_run(run_dict(args.excerpt_s / 60.0, veh))
    t0 = time.perf_counter()
    twin.simulate(ex, kernel="numpy")
    t_np = (time.perf_counter() - t0) * run.duration_s / ex.duration_s

    # Same traffic from the first arrival on, identical inputs for the FE comparison: no
    # roughness, ambient or damping.
    first = min((-30.0 - v["x"]) / v["speed_m_s"] if v["speed_m_s"] > 0 else
                (v["x"] - 110.0) / -v["speed_m_s"] for v in veh)
    shifted = [{**v, "x": v["x"] + v["speed_m_s"] * (first + 1.0)} for v in veh]
    # Both are compared at every time step (decimating undamped high modes would alias them).
    dt = resp.time_step_s
    plain = twin.load_run(run_dict(args.excerpt_s / 60.0, shifted, roughness="none",
                                   ambient="none", damping_ratio=0.0, anti_alias=False,
                                   noise={}, sample_rate_hz=1.0 / dt, time_step_s=dt,
                                   bridge_modes_up_to_hz=run.sample_rate_hz))
    deck = _deck_for(plain)
    tw = twin.simulate(plain)
    t0 = time.perf_counter()
    fe_d, fe_a = full_fe(plain, dt, deck.element_length_m)
    t_fe = (time.perf_counter() - t0) * run.duration_s / plain.duration_s
    dd = np.abs(tw.deflection_m - fe_d).max() / np.abs(fe_d).max()
    da = []
    for fc in (10.0, 30.0):
        # Accelerations below fc: the full mesh keeps every undamped high mode.
        sos = scipy.signal.butter(6, fc, fs=1.0 / dt, output="sos")
        lp = lambda a: scipy.signal.sosfiltfilt(sos, a, axis=0)  # noqa: E731
        da.append(np.abs(lp(tw.acceleration_m_s2) - lp(fe_a)).max() / np.abs(lp(fe_a)).max())

    real = run.duration_s
    print(f"{args.minutes:g} min of 25 + 30 + 25 m, {len(run.vehicles)} vehicles passing, "
          f"{len(SENSORS)} sensors at 200 Hz; time step {resp.time_step_s * 1e3:.3f} ms, "
          f"{resp.bare_frequencies_hz.size} deck modes, elements ≤ "
          f"{resp.element_length_m:.3f} m")
    print()
    print(f"{'method':<34}{'time (s)':>10}{'× real time':>13}{'vs twin':>10}")
    for name, t in (("(a) twin, compiled", t_c), ("(b) twin, numpy reference", t_np),
                    ("(c) full FE, LU every step", t_fe)):
        print(f"{name:<34}{t:>10.2f}{real / t:>13.1f}{t / t_c:>10.1f}")
    print()
    print(f"twin vs full FE over {args.excerpt_s:g} s of the traffic (smooth road, "
          f"undamped): deflections within {dd:.1e} of the largest, accelerations below "
          f"10 Hz within {da[0]:.1e}, below 30 Hz within {da[1]:.1e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
