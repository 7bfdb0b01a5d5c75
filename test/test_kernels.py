"""The compiled counting kernel and the numpy reference agree, and both agree with a dense
eigenvalue count of the uncondensed matrix."""

from __future__ import annotations

import numpy as np
import pytest

from bridge_modal.core import counting
from bridge_modal.core.assembly import DynamicStiffness
from bridge_modal.core.counting import CountingSystem
from bridge_modal.core.layout import build_layout
from bridge_modal.core.model import Bridge, Scenario
from bridge_modal.core.section import clamped_count, frequency_parameter, stiffness_functions
from conftest import half_car


def random_scenarios(n: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    br = Bridge((30.0, 40.0, 30.0), (1e11, 2e11, 1e11), (1e4, 1.2e4, 1e4))
    for _ in range(n):
        k = int(rng.integers(0, 9))
        yield Scenario(br, tuple(half_car(f"v{i}", float(rng.uniform(-3, 100)),
                                          wheelbase=float(rng.uniform(1, 12)))
                                 for i in range(k)))


def dense_count(lay, ds, omegas):
    """J from the dense inertia of the uncondensed matrix (no condensation, no kernel)."""
    J = []
    for om in omegas:
        lam = frequency_parameter(om, lay.section_length_m, lay.section_flexural_rigidity,
                                  lay.section_mass_per_length)
        F, d = stiffness_functions(lam)
        J.append(clamped_count(lam, d).sum()
                 + np.count_nonzero(np.linalg.eigvalsh(ds.dense(om)) < 0))
    return np.array(J)


def test_kernel_is_built():
    # `make install` compiles it; the numpy path is its reference, run only when asked for.
    assert counting.KERNEL == "compiled"


@pytest.mark.parametrize("sc", list(random_scenarios(8)))
def test_compiled_equals_numpy(sc):
    cs = CountingSystem(build_layout(sc))
    w = np.linspace(0.5, 400.0, 400)
    a, b = cs.evaluate(w), cs.evaluate_numpy(w)
    np.testing.assert_array_equal(a.count, b.count)
    np.testing.assert_array_equal(a.sign_f, b.sign_f)


@pytest.mark.parametrize("sc", list(random_scenarios(5, seed=11)))
def test_count_equals_dense_inertia(sc):
    lay = build_layout(sc)
    cs, ds = CountingSystem(lay), DynamicStiffness(lay)
    w = np.linspace(1.0, 300.0, 60)
    np.testing.assert_array_equal(cs.evaluate(w).count, dense_count(lay, ds, w))


def test_section_functions_static_limit_and_continuity():
    F, d = stiffness_functions(np.array([0.0, 1e-6]))
    np.testing.assert_allclose(F[0], [12, 6, 4, 12, 6, 2], rtol=1e-15)
    lo, _ = stiffness_functions(np.array([np.nextafter(1.5, 0)]))
    hi, _ = stiffness_functions(np.array([1.5]))
    np.testing.assert_allclose(lo, hi, rtol=1e-13)


def test_section_clamped_frequencies():
    # Clamped–clamped beam: λ = 4.73004074, 7.85320462, 10.9956078, …
    lam = np.array([4.7300, 4.7301, 7.8532, 7.8533, 10.9956, 10.9957, 300.0])
    _, d = stiffness_functions(lam)
    np.testing.assert_array_equal(clamped_count(lam, d), [0, 1, 1, 2, 2, 3, 94])  # 94 = #{n: (n + 1/2)π < 300}


def test_no_overflow_at_huge_lambda():
    F, d = stiffness_functions(np.array([800.0, 5000.0]))
    assert np.all(np.isfinite(F)) and np.all(np.isfinite(d))


def test_count_next_to_vehicle_poles():
    # Where ω is within a hair of a vehicle's rigid-ground frequency its condensed stiffness
    # blows up; the kernel keeps that mode as an explicit unknown instead. Oracle: the dense
    # inertia of the uncondensed matrix (no condensation, no poles).
    from bridge_modal.core.vehicle import rigid_ground_frequencies
    sc = Scenario(Bridge((30.0, 40.0, 30.0), 1e11, 1e4),
                  (half_car("A", 40.0), half_car("B", 45.05), half_car("C", 70.0,
                                                                       body_mass=3000.0)))
    lay = build_layout(sc)
    cs, ds = CountingSystem(lay), DynamicStiffness(lay)
    poles = np.unique(np.concatenate([rigid_ground_frequencies(v) for v in sc.vehicles]))
    offsets = np.array([1e-3, 1e-6, 1e-9, 1e-12])
    w = np.concatenate([poles[:, None] * (1 + offsets), poles[:, None] * (1 - offsets)]).ravel()
    np.testing.assert_array_equal(cs.evaluate(w).count, dense_count(lay, ds, w))


def test_interleaved_vehicles_keep_groups_about_a_wheelbase_long():
    """32 vehicles of 7 m wheelbase, one every metre: each wheel span holds 7 nodes, and the
    groups stay within two such spans (14 unknowns) instead of chaining into one group of the
    whole queue (it was 78 unknowns); the count still equals the dense inertia count."""
    sc = Scenario(Bridge((40.0,), 1e11, 1e4),
                  tuple(half_car(f"v{i}", 0.3 + 1.0 * i, wheelbase=7.0) for i in range(32)))
    lay = build_layout(sc)
    cs, ds = CountingSystem(lay), DynamicStiffness(lay)
    assert cs.max_group_size <= 2 * 7 * 2
    w = np.linspace(1.0, 120.0, 40)
    got = cs.evaluate(w)
    np.testing.assert_array_equal(got.count, dense_count(lay, ds, w))
    np.testing.assert_array_equal(got.count, cs.evaluate_numpy(w).count)


def test_kernel_handles_groups_larger_than_64_unknowns():
    """One 38 m vehicle whose wheels span 33 short ones: its wheel nodes must share a group or
    neighbouring ones, so a group of many nodes is unavoidable; the kernel must not fall back
    to numpy, and its count must equal the dense inertia count."""
    sc = Scenario(Bridge((40.0,), 1e11, 1e4),
                  (half_car("long", 1.0, wheelbase=38.0),) +
                  tuple(half_car(f"v{i}", 2.0 + 1.1 * i, wheelbase=0.9) for i in range(33)))
    lay = build_layout(sc)
    cs, ds = CountingSystem(lay), DynamicStiffness(lay)
    assert cs.max_group_size > 64
    w = np.linspace(1.0, 120.0, 40)
    got = cs.evaluate(w)
    np.testing.assert_array_equal(got.count, dense_count(lay, ds, w))
    np.testing.assert_array_equal(got.count, cs.evaluate_numpy(w).count)


def test_a_long_run_of_short_sections_is_split_and_stays_exact(monkeypatch):
    """12 short vehicles bunched into 1.4 m of a 30 m span: 23 consecutive sections of 4–8 cm,
    all under 2 % of the span. One rigid-link tree over all of them made term lists ~23 long (dense traffic
    ran out of memory building them). Split into runs of at most MAX_SHORT_RUN, the count
    still equals the dense inertia count of the uncondensed matrix, and the spectrum equals
    the one-tree solve's to the round-off of the 8 cm section now carried plainly,
    ~(30 m / 8 cm)³·eps = 5e-9."""
    from bridge_modal import solve
    sc = Scenario(Bridge((30.0,), 1e11, 1e4),
                  tuple(half_car(f"v{i}", 10.0 + 0.08 * i, wheelbase=0.5,
                                 body_mass=2000.0 + 700.0 * i) for i in range(12)))
    lay = build_layout(sc)
    cs, ds = CountingSystem(lay), DynamicStiffness(lay)
    short = lay.section_length_m < counting.SHORT_SECTION * 30.0
    assert short.sum() > counting.MAX_SHORT_RUN and cs.short_sections < short.sum()
    w = np.linspace(1.5, 150.0, 30)
    np.testing.assert_array_equal(cs.evaluate(w).count, dense_count(lay, ds, w))
    split = solve(sc, modes=40)
    monkeypatch.setattr(counting, "MAX_SHORT_RUN", 10_000)
    assert CountingSystem(lay).short_sections == short.sum()
    one_tree = solve(sc, modes=40)
    assert split.count_verified and one_tree.count_verified
    np.testing.assert_allclose(split.omegas_rad_s, one_tree.omegas_rad_s, rtol=3e-8)


def test_aberth_sums_in_blocks_equal_the_direct_sum(monkeypatch):
    # The blocks only bound memory; the sums are the direct formula's.
    from bridge_modal.core import spectrum
    rng = np.random.default_rng(5)
    x = np.sort(rng.uniform(1.0, 100.0, 700))
    act = np.sort(rng.choice(x.size, 300, replace=False))
    xa = x[act] * (1 + 1e-6)
    direct = np.array([sum(1.0 / (xa[i] - x[j]) for j in range(x.size) if j != act[i])
                       for i in range(act.size)])
    monkeypatch.setattr(spectrum, "ABERTH_ROWS", 64)
    np.testing.assert_allclose(spectrum._aberth_sums(xa, act, x), direct, rtol=1e-9)


def test_a_kernel_built_for_another_calling_convention_is_not_used(tmp_path):
    # A stale library (built before a change of _wwkernel.c) must not be called with the new
    # arguments: it is refused and the numpy path is used.
    import shutil
    import subprocess
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    src = tmp_path / "old.c"
    src.write_text("int ww_abi_version(void) { return 1; }\n"
                   "int ww_evaluate_layout(void) { return 0; }\n")
    lib = tmp_path / "old.so"
    subprocess.run([cc, "-shared", "-fPIC", str(src), "-o", str(lib)], check=True)
    assert counting._load_kernel(lib) is None
    assert counting._load_kernel(tmp_path / "missing.so") is None
    assert counting._load_kernel() is not None           # the one make install built


def _numpy_maps(lay):
    """The index maps of ``lay`` by the numpy builder (the reference)."""
    cs = CountingSystem.__new__(CountingSystem)
    cs.layout, cs._c_args, cs._nv = lay, None, len(lay.vehicles)
    cs._L, cs._EI = lay.section_length_m, lay.section_flexural_rigidity
    cs._m = lay.section_mass_per_length
    cs._index_numpy(lay)
    return cs


def map_scenarios(n: int, seed: int):
    """Random traffic with clusters at a support, wheels at the abutments, and jams of
    sections a few centimetres long (rigid-link runs, split at 16)."""
    rng = np.random.default_rng(seed)
    br = Bridge((30.0, 40.0, 30.0), 1e11, 1e4)
    for k in range(n):
        xs = list(rng.uniform(-5, 100, int(rng.integers(0, 12))))
        if k % 3 == 0:
            xs += list(30.0 + rng.uniform(-0.05, 0.05, 3)) + [0.001, 99.999]
        if k % 4 == 0:
            xs += list(40 + np.cumsum(rng.uniform(0.01, 0.12, 30)))
        yield Scenario(br, tuple(half_car(f"v{i}", float(x),
                                          wheelbase=float(rng.uniform(0.05, 8)))
                                 for i, x in enumerate(xs)))


@pytest.mark.parametrize("sc", list(map_scenarios(40, seed=21)))
def test_the_kernel_builds_the_numpy_index_maps(sc):
    lay = build_layout(sc)
    a, b = CountingSystem(lay), _numpy_maps(lay)
    for name in ("_sec_kind", "_group", "_w_local", "_t_local", "_group_sizes", "_sec_id",
                 "_sec_comp", "_sec_flat", "_sec_scale", "_pad_flat"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert (a.short_sections, a.n_groups, a.block_size, a.n_unknowns, a._stride) == \
        (b.short_sections, b.n_groups, b.block_size, b.n_unknowns, b._stride)
    for x, y in zip(a._w_terms + a._t_terms + tuple(a._sec_where),
                    b._w_terms + b._t_terms + tuple(b._sec_where)):
        np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(a._sec_flat0, b._kernel_flat(b._sec_where))
    if sc.vehicles:
        for name in ("_veh_id", "_veh_comp", "_veh_flat", "_veh_scale", "_host_group"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
        for x, y in zip(a._wheel_terms + tuple(a._veh_where),
                        b._wheel_terms + tuple(b._veh_where)):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(a._veh_flat0, b._kernel_flat(b._veh_where))


def test_map_scenarios_reach_rigid_link_runs():
    # The comparison above covers the hard cases: short sections and long term lists.
    cs = [CountingSystem(build_layout(sc)) for sc in map_scenarios(40, seed=21)]
    assert sum(c.short_sections > 0 for c in cs) >= 20
    assert max(c._w_terms[0].shape[1] for c in cs) > 50


def test_a_solve_without_the_compiled_kernel_refuses_with_the_fix_unless_numpy_is_asked_for():
    # The numpy path is the kernel's oracle, not its equal: it is not taken unasked. A build
    # that failed says so, with the fix, at the first solve (not at import: reading bags and
    # files needs no solver); BRIDGE_MODAL_KERNEL=numpy runs the reference on request.
    import os
    import subprocess
    import sys
    # (The package imports the kernel at once: the module is loaded again, library gone.)
    code = ("import importlib, bridge_modal.core.native as n, bridge_modal.core.counting as c; "
            "n.load = lambda *a, **k: None; c = importlib.reload(c); print(c.KERNEL); "
            "from bridge_modal.core.model import Bridge, Scenario; "
            "from bridge_modal.core.layout import build_layout; "
            "cs = c.CountingSystem(build_layout(Scenario(Bridge((20.0,), 1e9, 1e3)))); "
            "print(cs.evaluate(__import__('numpy').array([10.0])).count)")
    env = {k: v for k, v in os.environ.items() if k != "BRIDGE_MODAL_KERNEL"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert r.returncode == 1 and r.stdout.split() == ["missing"], r.stdout + r.stderr
    assert "BridgeModalError: solver: the compiled counting kernel" in r.stderr
    assert "make install" in r.stderr
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       env={**env, "BRIDGE_MODAL_KERNEL": "numpy"})
    # 20 m, EI 1e9, m 1e3: f1 = π/(2 L²)·sqrt(EI/m) = 3.93 Hz, ω1 = 24.7 rad/s > 10.
    assert r.returncode == 0 and r.stdout.split() == ["numpy", "[0]"], r.stdout + r.stderr
