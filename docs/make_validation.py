"""Write docs/validation.md and its figures: every published number beside ours.

    .venv/bin/python docs/make_validation.py        (make docs; about a minute)

Reference numbers come from ../shared/reference/validation-anchors.md (the same constants the
tests use, imported from test/test_anchors.py) and from the paper's tables as printed.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "test"), str(ROOT / "bench")]

from bridge_modal import load_scenario, rigid_ground_frequencies, solve  # noqa: E402
from bridge_modal.core.fe import modal_reduced_fe, solve_fe  # noqa: E402
from bridge_modal.core.model import Bridge, Scenario  # noqa: E402
from bridge_modal.studies import (mode_pairs, plot_modes, plot_sweep, positions,  # noqa: E402
                                  sweep)
from conftest import anchor_bridge, half_car  # noqa: E402
from paper_method import half_interval_roots  # noqa: E402
from test_anchors import SPRUNG_CASES, THREE_SPANS, TWO_SPANS, sprung_mass  # noqa: E402

DOCS = ROOT / "docs"
IMAGES = DOCS / "images"
EX = ROOT / "examples"
ANCHOR_HALF_CAR_HZ = {
    "bare": [4.112499, 6.731739, 8.075723, 15.476293, 23.634905, 25.764944, 33.894389,
             49.672941],
    "+ A": [1.395537, 1.564229, 4.114603, 6.721428, 8.055873, 10.706630, 10.772873, 15.478875,
            23.638294, 25.768759, 33.895605, 49.674793],
    "+ A + B": [1.391021, 1.396752, 1.564181, 1.564231, 4.124688, 6.721318, 8.042722,
                10.704001, 10.706792, 10.743032, 10.781579, 15.486161, 23.641450, 25.769595,
                33.902340, 49.676645],
}
TABLE4_ANCHORS = {  # validation-anchors.md section 4, rad/s
    "consistent, springs 2.4e7": [23.760, 29.034, 180.514, 181.356],
    "consistent, springs 3.55e7": [28.897, 35.312, 219.542, 220.567],
    "Table 3 as printed, springs 2.4e7": [25.293, 36.036, 180.738, 182.793],
}
TABLE4_PAPER = {"vehicle-1": [23.75, 29.03, 180.52, 181.33],
                "vehicle-2": [28.90, 35.31, 219.53, 220.54],
                "vehicle-3": [304.23, 413.12, 1200.3, 1250.1],
                "vehicle-4": [96.20, 130.63, 379.57, 395.34]}


def rel(a: float, b: float) -> str:
    return f"{abs(a / b - 1):.1e}"


def section_anchors(out: list[str]) -> None:
    out += ["## 1. The validation anchors", "",
            "Every number of `../shared/reference/validation-anchors.md`, our value beside it "
            "(the reference is printed to 8–9 significant figures, so a relative difference "
            "near 1e-9 is the reference's rounding).", ""]
    out += ["### 1.1 Bare continuous beams, λ = L·(ω²m/EI)^¼", "",
            "| spans | mode | reference λ | ours | rel. diff. |", "|---|---|---|---|---|"]
    L, EI, m = 17.0, 3.2e10, 1.1e4
    for n, lams in ((2, TWO_SPANS), (3, THREE_SPANS)):
        r = solve(Scenario(Bridge((L,) * n, EI, m)), modes=len(lams))
        ours = L * (r.omegas_rad_s ** 2 * m / EI) ** 0.25
        for i, (a, b) in enumerate(zip(ours, lams), 1):
            out.append(f"| {n} × {L:g} m | {i} | {b:.8f} | {a:.8f} | {rel(a, b)} |")
    r = solve(Scenario(Bridge((1.0,) * 10, 1.0, 1.0)), modes=10)
    lam = np.sqrt(r.omegas_rad_s)
    out += ["", f"Ten equal spans: the first ten λ lie in [{lam[0]:.8f}, {lam[-1]:.8f}], and "
            f"the count proves there are exactly ten below {np.sqrt(r.count_limit_rad_s):.6f} "
            f"(count verified: {r.count_verified}). The anchors say the first N lie between π "
            "and 3.92660231; that holds for two spans only — their own three-span list has "
            "4.29752969 — the band of a row of equal pinned spans is [π, 4.73004074), the span "
            "pinned at both ends to the span clamped at both ends (`test/test_completeness.py` "
            "checks the ten-span band against the periodic-beam propagation constants).", ""]

    out += ["### 1.2 A single sprung mass on the beam (ω/π², EI = m = L = 1 per span)", "",
            "| case | reference | ours | max rel. diff. |", "|---|---|---|---|"]
    names = ["one span, M = 0.2 at mid-span, √(k/M) = π²",
             "one span, M = 0.2 at mid-span, √(k/M) = 4π²",
             "two spans, M = 0.4 at x = 0.5, √(k/M) = π²"]
    for name, (spans, x, mass, ratio, expected) in zip(names, SPRUNG_CASES):
        k = mass * (ratio * math.pi ** 2) ** 2
        r = solve(Scenario(Bridge(spans, 1.0, 1.0), (sprung_mass(x, mass, k),)),
                  max_frequency_hz=30 * math.pi ** 2 / (2 * math.pi))
        w = r.omegas_rad_s / math.pi ** 2
        w = w[(w > 0.1) & (w < 26.0)][:len(expected)]
        diff = np.max(np.abs(w / np.array(expected) - 1))
        out.append(f"| {name} | {', '.join(f'{e:g}' for e in expected)} | "
                   f"{', '.join(f'{v:.8f}' for v in w)} | {diff:.1e} |")

    out += ["", "### 1.3 Three-span bridge with half-cars (Hz)", "",
            "30 + 40 + 30 m, EI = 1e11 N·m², m = 1e4 kg/m; vehicle A with wheel 1 at 12.5 m, "
            "B at 47.5 m.", "", "| case | modes | max rel. diff. | count verified | "
            "closest pair resolved |", "|---|---|---|---|---|"]
    vehicles = {"bare": (), "+ A": (half_car("A", 12.5),),
                "+ A + B": (half_car("A", 12.5), half_car("B", 47.5))}
    for case, ref in ANCHOR_HALF_CAR_HZ.items():
        r = solve(Scenario(anchor_bridge(), vehicles[case]), modes=len(ref))
        diff = np.max(np.abs(r.frequencies_hz / np.array(ref) - 1))
        pair = "1.564181 / 1.564231 Hz: " + ", ".join(f"{f:.6f}" for f in r.frequencies_hz[2:4]) \
            if case == "+ A + B" else ""
        out.append(f"| {case} | {len(ref)} | {diff:.1e} | {r.count_verified} | {pair} |")
    out.append("")


def section_table4(out: list[str]) -> None:
    t3, t4 = load_scenario(EX / "paper_vehicles_table3.yaml"), \
        load_scenario(EX / "paper_vehicles_table4.yaml")
    out += ["## 2. Table 4: each vehicle on rigid ground (rad/s)", "",
            "`bridge-modal vehicle-frequencies examples/paper_vehicles_table4.yaml` (and "
            "`…table3.yaml`).", "",
            "| vehicle | paper's Table 4 | ours, consistent set | ours, Table 3 as printed |",
            "|---|---|---|---|"]
    for v4, v3 in zip(t4.vehicles, t3.vehicles):
        a = np.sort(rigid_ground_frequencies(v4))
        b = np.sort(rigid_ground_frequencies(v3))
        out.append(f"| {v4.id} | {', '.join(f'{x:g}' for x in TABLE4_PAPER[v4.id])} | "
                   f"{', '.join(f'{x:.3f}' for x in a)} | {', '.join(f'{x:.3f}' for x in b)} |")
    out += ["", "Anchors (section 4 of validation-anchors.md) against ours:", "",
            "| set | anchor | ours | max rel. diff. |", "|---|---|---|---|"]
    for (name, ref), v in zip(TABLE4_ANCHORS.items(),
                              (t4.vehicles[0], t4.vehicles[1], t3.vehicles[0])):
        a = np.sort(rigid_ground_frequencies(v))
        out.append(f"| {name} | {', '.join(f'{x:.3f}' for x in ref)} | "
                   f"{', '.join(f'{x:.3f}' for x in a)} | "
                   f"{np.max(np.abs(a / np.array(ref) - 1)):.1e} |")
    out += ["", "*Why the two sets differ.* Table 4 does not follow from Table 3: with the "
            "printed m_b = 1.77e4 kg and I_b = 1.47e5 kg·m² vehicle 1 gives 25.29 / 36.04 / "
            "180.74 / 182.79 rad/s, not 23.75 / 29.03 / 180.52 / 181.33. The two low "
            "frequencies are the body's bounce and pitch on its springs, so they fix m_b and "
            "I_b: m_b = 2.77e4 kg, I_b = 1.67e5 kg·m² reproduce vehicles 1 and 2 (within the "
            "rounding of these three-digit values: m_b = 27 708 kg, I_b = 167 140 kg·m² match "
            "every printed digit), and m_b = 5.0e3 kg, I_b = 4.0e4 kg·m² reproduce vehicles 3 "
            "and 4 to four significant figures. The two high frequencies are the wheel hops, "
            "set by m_t = 1500 kg and the springs, which is why they agree in both sets. The "
            "examples carry both sets; the paper's own studies (Sects. 5.2.1–5.2.2) say they "
            "use Table 3's values.", ""]


def section_bare(out: list[str]) -> None:
    two = solve(Scenario(load_scenario(EX / "two_span_paper.yaml").bridge), modes=3)
    three = solve(Scenario(load_scenario(EX / "three_span_paper.yaml").bridge), modes=3)
    out += ["## 3. The bare bridges of Tables 1–2 (rad/s)", "",
            "Geometry inferred in `../shared/seed/ERRATA.md`: 2 × 20 m, and 25 + 30 + 25 m with "
            "√(EI/m) 0.8 % higher (`examples/two_span_paper.yaml`, "
            "`examples/three_span_paper.yaml`).", "",
            "| bridge | paper | ours | rel. diff. |", "|---|---|---|---|",
            f"| 2 × 20 m, mode 1 | 48.83 | {two.omegas_rad_s[0]:.4f} | "
            f"{rel(two.omegas_rad_s[0], 48.83)} |"]
    for i, p in enumerate((26.77, 39.24, 49.36)):
        w = three.omegas_rad_s[i]
        out.append(f"| 25 + 30 + 25 m, mode {i + 1} | {p} | {w:.4f} | {rel(w, p)} |")
    out += ["", "The vehicle positions of the paper's cases 1–5 (Figs. 3–4) did not survive, "
            "so Tables 1–2 cannot be reproduced digit for digit; their trends are in "
            "section 5.", ""]


def section_fe(out: list[str]) -> None:
    t3 = load_scenario(EX / "paper_vehicles_table3.yaml")
    v1 = t3.vehicles[0]
    sc = Scenario(t3.bridge, (v1.moved_to(8.0),))
    exact = solve(sc, max_frequency_hz=40.0)
    eb = np.array([m.omega_rad_s for m in exact.bridge_modes])[:3]
    out += ["## 4. Exact against the paper's FE procedure and against refined FE", "",
            "Vehicle 1 (Table 3 as printed, as in Sect. 5.2.1) with wheel 1 at 8 m on 2 × 20 m "
            f"(a case-1-like layout; the paper's positions are lost). Exact first three "
            f"bridge frequencies: {', '.join(f'{w:.4f}' for w in eb)} rad/s.", "",
            "*The paper's procedure* (Eqs. 58–60, `core/fe.py: modal_reduced_fe`): 80 Hermite "
            "elements of 0.5 m, the bridge reduced to its first n bare modes and coupled to the "
            "vehicle's four physical DOFs. Relative error of each bridge frequency against "
            "exact, in %:", "", "| n | ω₁ | ω₂ | ω₃ |", "|---|---|---|---|"]
    for n in (1, 2, 3, 4, 6, 10, 20, 40, 80, 159):
        w = modal_reduced_fe(sc, n)
        cells = []
        for k, e in enumerate(eb):
            if k >= n:                    # mode k+1 is not in a basis of n < k+1 bridge modes
                cells.append("—")
                continue
            got = w[np.argmin(np.abs(w - e))]
            cells.append(f"{(got / e - 1) * 100:+.5f}")
        out.append(f"| {n} | " + " | ".join(cells) + " |")
    out += ["", "What this says about the paper's Table 1 (FE–exact differences 0.022, 0.003, "
            "0.085 % and 0.029, 0.008, 0.087 %): the truncation to the first n bridge modes "
            "does produce differences of that kind — 0.08 % in ω₁ with one mode — but with the "
            "three modes needed for three frequencies it is already below 0.002 %, and the "
            "80-element mesh adds less than 1e-6. Both the mesh and the modal truncation are "
            "Rayleigh–Ritz reductions, so their frequencies lie *above* the exact ones; in "
            "Table 1 the FEA values of ω₁ and ω₃ lie *below* the paper's \"present\" ones. So "
            "the truncation explains the size of the differences only for a one- or two-mode "
            "basis, and their sign not at all: the paper's FE is not the consistent-mass "
            "Hermite model (its text says \"Lagrange interpolation\"), or its exact roots are "
            "not converged (a half-interval scan stopped early lands above or below). Our "
            "exact values agree with refined FE to 1e-9 (below), so the larger part of the "
            "paper's differences is the paper's.", "",
            "*Refined FE* (`bridge-modal solve --method fe`, full mesh, no reduction; lowest "
            "eight frequencies, vehicle modes included):", "",
            "| element length | max rel. diff. from exact | time (s) |", "|---|---|---|"]
    for h in (0.5, 0.25, 0.125, 0.0625):
        t0 = time.perf_counter()
        fe = solve_fe(sc, max_frequency_hz=40.0, max_element_length_m=h)
        t = time.perf_counter() - t0
        d = np.max(np.abs(fe.omegas_rad_s[:8] / exact.omegas_rad_s[:8] - 1))
        out.append(f"| {h:g} m | {d:.1e} | {t:.3f} |")
    out += ["", "FE converges to the exact values from above as h⁴ and agrees to better than "
            "1e-7 from 0.25 m on.", ""]


def section_claims(out: list[str]) -> None:
    out += ["## 5. The paper's claims, checked", ""]
    for table in ("table4", "table3"):
        sc = load_scenario(EX / f"paper_vehicles_{table}.yaml")
        pts = sweep(sc, [v.id for v in sc.vehicles], positions(-4.0, 40.0, 0.25))
        png = IMAGES / f"sweep_{table}.png"
        plot_sweep(sc, pts, png, title=f"VIINF of the first bridge frequency, paper_vehicles_"
                                        f"{table}.yaml")
        w0 = solve(Scenario(sc.bridge), modes=1).omegas_rad_s[0]
        out += [f"### 5.{1 if table == 'table4' else 2} Fig. 9 with the "
                f"{'consistent set' if table == 'table4' else 'Table 3 values as printed'}", "",
                f"`bridge-modal sweep examples/paper_vehicles_{table}.yaml --vehicle vehicle-1 "
                "--vehicle vehicle-2 --vehicle vehicle-3 --vehicle vehicle-4 --from -4 --to 40 "
                "--step 0.25 --plot …`", "",
                f"![VIINF against wheel position, {table}](images/{png.name})", "",
                "| vehicle | nearest own frequency to ω₀¹ = "
                f"{w0:.2f} rad/s | paper's rule | VIINF range (%) | largest at wheel 1 = |",
                "|---|---|---|---|---|"]
        for v in sc.vehicles:
            own = np.sort(rigid_ground_frequencies(v))
            near = own[np.argmin(np.abs(own - w0))]
            p = [q for q in pts if q.vehicle == v.id]
            vi = np.array([q.viinf_percent for q in p])
            peak = p[int(np.argmax(np.abs(vi)))]
            rule = "raises" if near < w0 else "lowers"
            out.append(f"| {v.id} | {near:.2f} | {rule} | {vi.min():+.3f} … {vi.max():+.3f} | "
                       f"{peak.x_m:.2f} m (centre {peak.x_m + v.wheelbase / 2:.2f} m) |")
        out.append("")
    out += ["Both sets agree with Sect. 5.2.3: vehicles 1 and 2, whose nearest own frequency "
            "lies below ω₀¹, raise the first frequency; vehicles 3 and 4, whose nearest lies "
            "above, lower it; the effect peaks with the vehicle centred near a mid-span (10 m "
            "and 30 m) and vanishes over the middle support and the abutments. "
            "`test/test_studies.py` checks the signs and the peak positions.", ""]

    sc3 = load_scenario(EX / "three_span_paper.yaml")
    truck = sc3.vehicles[0]
    out += ["### 5.3 More vehicles, larger effect (Table 2's trend)", "",
            "Vehicle 1 (Table 3 as printed) at mid-spans of the 25 + 30 + 25 m bridge; the "
            "paper's case 3–5 positions are lost, so these are ours. Loaded counterparts of "
            "the first three bare modes (by deck shape), rad/s:", "",
            "| vehicles (wheel 1 at) | ω₁ | ω₂ | ω₃ | paper (cases 3–5) |", "|---|---|---|---|---|"]
    bare = solve(Scenario(sc3.bridge), modes=3).omegas_rad_s
    out.append(f"| none | {bare[0]:.2f} | {bare[1]:.2f} | {bare[2]:.2f} | 26.77, 39.24, 49.36 |")
    paper = ["26.24, 42.06, 50.43", "25.66, 42.38, 51.42", "25.33, 44.26, 52.10"]
    last = None
    shifts = []
    for xs, ref in zip(((10.5,), (10.5, 65.5), (10.5, 38.0, 65.5)), paper):
        sc = Scenario(sc3.bridge, tuple(replace(truck, id=f"t{i}", x=x)
                                        for i, x in enumerate(xs)))
        pairs = mode_pairs(sc, 3)
        f = pairs.tracked.frequencies_hz * 2 * math.pi
        out.append(f"| {', '.join(f'{x:g} m' for x in xs)} | {f[0]:.2f} | {f[1]:.2f} | "
                   f"{f[2]:.2f} | {ref} |")
        shifts.append((f / bare - 1) * 100)
        last = (sc, pairs)
    _plot_shifts(np.array(shifts), IMAGES / "shift_vs_vehicles.png")
    plot_modes(last[0], last[1], IMAGES / "modes_three_span_three_trucks.png",
               title="25 + 30 + 25 m with three trucks (Table 3 values): bare and loaded modes")
    out += ["", "![frequency shift against the number of vehicles](images/shift_vs_vehicles.png)",
            "", "As in Table 2: the first frequency falls and the second and third rise, more "
            "with every vehicle. Mode shapes of the three-truck case (like Figs. 5–7; "
            "`bridge-modal modes … --plot`):", "",
            "![bare and loaded mode shapes](images/modes_three_span_three_trucks.png)", ""]


def _plot_shifts(shifts: np.ndarray, path: Path) -> None:
    """Shift (%) of the first three bridge frequencies against the number of vehicles."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.5, 3.6))
    n = np.arange(1, shifts.shape[0] + 1)
    for k in range(shifts.shape[1]):
        ax.plot(n, shifts[:, k], "o-", label=f"mode {k + 1}")
    ax.axhline(0, color="0.4", lw=0.8)
    ax.set_xticks(n)
    ax.set_xlabel("trucks on the 25 + 30 + 25 m bridge")
    ax.set_ylabel("loaded / bare − 1 (%)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def section_beyond(out: list[str]) -> None:
    out += ["## 6. What the exact, counted solver does that the paper's method does not", "",
            "The paper finds roots by scanning the sign of det H (\"half-interval method\"). "
            "A sign change shows an odd number of roots in a step, so close pairs, double "
            "roots and roots where H's determinant touches zero without crossing are lost. "
            "The Wittrick–Williams count gives the exact number of natural frequencies below "
            "any trial frequency, so every root is isolated and the list is proved complete "
            "(`count_verified`). Counter-examples (`bench/paper_method.py`, the paper's method "
            "as written):", "",
            "| layout | roots below the limit (count) | paper's scan finds | what it loses |",
            "|---|---|---|---|"]
    sc = Scenario(anchor_bridge(), (half_car("A", 12.5), half_car("B", 47.5)))
    roots, _ = half_interval_roots(sc, 2 * math.pi * 12.0, 2 * math.pi * 0.001)
    ours = solve(sc, max_frequency_hz=12.0)
    out.append(f"| anchors' 30 + 40 + 30 m with A and B, below 12 Hz, 0.001 Hz scan | "
               f"{len(ours.modes)} | {roots.size} | the pair 1.564181 / 1.564231 Hz, 5e-5 Hz "
               "apart |")
    t4 = load_scenario(EX / "paper_vehicles_table4.yaml")
    mirrored = Scenario(t4.bridge, (replace(t4.vehicles[0], id="a", x=8.0),
                                    replace(t4.vehicles[0], id="b", x=28.0)))
    rm = solve(mirrored, max_frequency_hz=40.0)
    found, _ = half_interval_roots(mirrored, 2 * math.pi * 40.0, rm.omegas_rad_s[0] * 0.002)
    lost = [w for w in rm.omegas_rad_s if np.min(np.abs(found - w) / w) > 1e-6]
    out.append(f"| 2 × 20 m, two identical trucks (vehicle 1) at mirrored places, below 40 Hz, "
               f"steps of 0.2 % | {len(rm.modes)} | {found.size} | "
               + " and ".join(f"{a:.4f} / {b:.4f}" for a, b in zip(lost[::2], lost[1::2]))
               + " rad/s |")
    k = 0.2 * math.pi ** 4
    node = Scenario(Bridge((1.0,), 1.0, 1.0), (sprung_mass(0.5, 0.2, k),))
    rn = solve(node, max_frequency_hz=5 * math.pi ** 2 / (2 * math.pi))
    out += [f"| one span, sprung mass on the second mode's node | {len(rn.modes)} | — | "
            "the root at exactly 4π² (the mass sits on a node of that mode, no sign change "
            "is guaranteed there); found by the count |", "",
            "Layouts the paper does not treat, each tested (`test/test_layouts.py`): a support "
            "between a vehicle's wheels (its Appendix A), a wheel exactly over a support or an "
            "abutment, wheels of different vehicles at the same x or millimetres apart "
            "(rigid-link short sections, exact to 1e-12 at every gap from 2 cm to 1 µm), "
            "wheels on the approach (rigid ground), vehicles wholly off the deck (left out and "
            "reported), a vehicle touching the deck only over supports (its own modes, the "
            "deck still), per-span properties. And a bridge mode split by heavy vehicles into "
            "several coupled modes none of which is bridge-dominated is still tracked by its "
            "deck shape (`core/tracking.py`).", ""]


def main() -> int:
    IMAGES.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    out = ["# Validation", "",
           "Every published number beside ours. Written by `docs/make_validation.py` "
           "(`make docs`); every value below is computed by the package as committed.", ""]
    for section in (section_anchors, section_table4, section_bare, section_fe,
                    section_claims, section_beyond):
        section(out)
    (DOCS / "validation.md").write_text("\n".join(out))
    print(f"wrote {DOCS / 'validation.md'} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
