"""Every natural frequency below a limit, none missed, none invented.

Given a batched evaluator of the Wittrick–Williams count J(ω) and the pole-free characteristic
function F(ω) (``counting.py``), the roots are found in three stages:

1. **Bracket.** Evaluate J on a set of trial points: a grid uniform in √ω (beam roots are evenly
   spaced in λ ∝ √ω) on a cold start, or the gaps between the previous layout's roots on a warm
   start. Consecutive points whose counts differ bracket that many roots.
2. **Isolate** every bracket holding more than one root until each holds exactly one — or, if it
   shrinks below the tolerance still holding k, report a root of multiplicity k. Nothing here
   depends on signs, so close pairs and double roots (symmetric layouts, identical vehicles,
   equal spans) are found like any other root.
3. **Polish** the root in each one-root bracket on F.

Stages 2 and 3 run in one of two ways. Compiled (``isolate=CountingSystem.isolate``, the norm):
the kernel splits each bracket into as many pieces as it holds roots, then polishes the pieces
in ascending order by secant steps on F with the nearest other roots divided out (those found
below, the guesses or midpoints above), safeguarded as in Brent's method; J decides which end
of the bracket each new point replaces (sign F = (−1)^J, both from the same pivots), so the
bracket stays proved at every step, and a root is done when its bracket is 2·VERIFY_TOLERANCE
wide, with the secant of F across it as the value. Reference (here, batched on any
evaluator): multisection rounds on J, then a vectorised bracketed Newton iteration with the
Ehrlich–Aberth correction, each root verified by J at root·(1 ± 1e-10) and finished by the
secant between those probes; a root the probes do not confirm is bisected on J.

The result says how far the proof reaches: J at the top bracket equals the number of roots
returned.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from bridge_modal.core.counting import Evaluation, Isolated
from bridge_modal.errors import BridgeModalError

Evaluator = Callable[[np.ndarray], Evaluation]

#: Brackets narrower than this (relative) that still hold several roots are a repeated root.
MULTIPLE_ROOT_TOLERANCE = 1e-12
#: Every polished root is checked by the count at root·(1 ± this).
VERIFY_TOLERANCE = 1e-10
#: Newton may stop once its relative step is below this, the secant between the
#: verification probes finishing the root (see ``_polish``) ...
SECANT_READY = 1e-7
#: ... provided (step)² ≤ this × VERIFY_TOLERANCE × (relative distance to the bracket's ends).
EARLY_MARGIN = 1e-3
#: Bracketing points keep at least this relative distance from vehicle poles.
POLE_CLEARANCE = 1e-6
#: At most this many roots in one search. Work and memory grow linearly with the roots (the
#: Aberth sums below run in row blocks), and the limit turns an absurd request into a clear
#: error rather than minutes of work; 10 000 modes is far beyond any monitoring use.
MAX_ROOTS = 10_000
#: Rows of the Ehrlich–Aberth sums formed at once (bounds their memory to ROWS × roots).
ABERTH_ROWS = 256


@dataclass
class RootSet:
    """Roots found by :func:`find_roots`.

    Attributes:
        omegas: roots in rad/s, ascending, repeated roots repeated.
        multiplicity: for each entry of ``omegas``, the multiplicity of its root.
        verified: the count at ``limit`` equals the number of roots returned below it, and every
            root was isolated by the count.
        limit: the trial frequency (rad/s) of that final count.
        count_at_limit: J(limit).
        evaluations: trial frequencies evaluated.
        problems: notes on numerical trouble.
    """

    omegas: np.ndarray
    multiplicity: np.ndarray
    verified: bool
    limit: float
    count_at_limit: int
    evaluations: int = 0
    problems: list[str] = field(default_factory=list)


def _off_poles(omegas: np.ndarray, avoid: np.ndarray | None) -> np.ndarray:
    """``omegas`` (rad/s) with those within POLE_CLEARANCE of a pole in ``avoid`` (sorted)
    moved that far from it. Bracketing points are ours to choose: keep them off the vehicles'
    rigid-ground frequencies, where the condensed vehicle stiffness is nearly singular and
    the elimination loses digits."""
    omegas = np.asarray(omegas, dtype=float)
    if avoid is None or avoid.size == 0 or omegas.size == 0:
        return omegas
    i = np.clip(np.searchsorted(avoid, omegas), 1, avoid.size) - 1
    for pole in (avoid[i], avoid[np.minimum(i + 1, avoid.size - 1)]):
        close = np.abs(omegas - pole) < POLE_CLEARANCE * pole
        side = np.where(omegas >= pole, 1.0, -1.0)
        omegas = np.where(close, pole * (1.0 + side * POLE_CLEARANCE), omegas)
    return omegas


class _Points:
    """Evaluated trial points, kept sorted by ω."""

    def __init__(self, evaluate: Evaluator, avoid: np.ndarray | None = None):
        self._evaluate = evaluate
        self._avoid = np.sort(np.asarray(avoid, dtype=float)) if avoid is not None else None
        self.w = np.zeros(1)
        self.j = np.zeros(1, dtype=np.int64)
        self.logf = np.full(1, np.nan)
        self.sign = np.zeros(1)
        self.n_evals = 0
        self.non_monotone = False      # set if the count ever decreased with ω

    def add(self, omegas: np.ndarray, keep_off_poles: bool = True,
            exact: np.ndarray | None = None) -> None:
        """Evaluate ``omegas`` (rad/s; moved off the poles if ``keep_off_poles``) and
        ``exact`` (taken as given) in one batch."""
        omegas = np.asarray(omegas, dtype=float)
        if keep_off_poles:
            omegas = _off_poles(omegas, self._avoid)
        if exact is not None:
            omegas = np.concatenate([omegas, np.asarray(exact, dtype=float)])
        omegas = np.unique(omegas)
        omegas = omegas[(omegas > 0) & ~np.isin(omegas, self.w)]
        if omegas.size == 0:
            return
        ev = self._evaluate(omegas)
        self.n_evals += omegas.size
        w = np.concatenate([self.w, ev.omega_rad_s])
        order = np.argsort(w, kind="stable")
        self.w = w[order]
        self.j = np.concatenate([self.j, ev.count])[order]
        self.logf = np.concatenate([self.logf, ev.log_abs_f])[order]
        self.sign = np.concatenate([self.sign, ev.sign_f])[order]
        # A count that decreases with ω would be a numerical failure of the count itself.
        if np.any(np.diff(self.j) < 0):
            self.non_monotone = True


def _grid(top: float, n: int) -> np.ndarray:
    return top * (np.arange(1, n + 1) / n) ** 2


def _aberth_sums(xa: np.ndarray, act: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Σ_{j ≠ act[i]} 1 / (xa[i] − x[j]) for each active root i, in blocks of ABERTH_ROWS
    rows so that memory stays linear in the number of roots."""
    out = np.empty(xa.size)
    for lo in range(0, xa.size, ABERTH_ROWS):
        hi = min(lo + ABERTH_ROWS, xa.size)
        diff = xa[lo:hi, None] - x[None, :]
        diff[np.arange(hi - lo), act[lo:hi]] = np.inf
        out[lo:hi] = (1.0 / diff).sum(axis=1)
    return out


def find_roots(evaluate: Evaluator, *, n_modes: int | None = None,
               omega_max: float | None = None, omega_scale: float = 1.0,
               guesses: ArrayLike | None = None, rel_tol: float = 1e-13,
               max_rounds: int = 200, avoid: ArrayLike | None = None,
               windows: Sequence[tuple[float, float]] | None = None,
               isolate: Callable[..., Isolated] | None = None) -> RootSet:
    """All natural frequencies up to ``n_modes`` roots, up to ``omega_max``, or inside given
    ``windows`` (rad/s).

    Args:
        evaluate: batched J and F evaluator.
        n_modes: how many of the lowest roots (a repeated root at the end is kept whole).
        omega_max: upper limit in rad/s (used if ``n_modes`` is None).
        omega_scale: a rough size of the lowest root (rad/s), for the cold search.
        guesses: previous roots (rad/s) for a warm start.
        rel_tol: relative width to which roots are polished.
        max_rounds: safety cap on bisection rounds.
        avoid: frequencies (rad/s) that bracketing points should not sit on (vehicle poles).
        windows: disjoint intervals (lo, hi) in rad/s: every root inside them, each window's
            count proved by J at its two ends (used when only some modes matter).
        isolate: stages 2 and 3 compiled (``CountingSystem.isolate``): given the brackets of
            stage 1, it isolates and polishes every root in one call. Without it they run
            here, batched, on ``evaluate`` (the reference path).
    """
    if sum(a is not None for a in (n_modes, omega_max, windows)) != 1:
        raise ValueError("give exactly one of n_modes, omega_max and windows")
    avoid_arr = None if avoid is None else np.sort(np.asarray(avoid, dtype=float))
    problems: list[str] = []
    guess_arr = np.unique(np.asarray(guesses, dtype=float)) if guesses is not None else None
    if guess_arr is not None:
        guess_arr = guess_arr[np.isfinite(guess_arr) & (guess_arr > 0)]
        if guess_arr.size == 0:
            guess_arr = None

    # ---- 1. bracket: by request -----------------------------------------------------------
    win: np.ndarray | None = None
    if windows is not None:
        win = np.array(sorted((float(a), float(b)) for a, b in windows)).reshape(-1, 2)
        between = _between_guesses(win, guess_arr)
        if isolate is not None:
            return _windows_compiled(evaluate, isolate, win, between, guess_arr, avoid_arr)
    pts = _Points(evaluate, avoid_arr)
    if win is not None:
        top_w = _bracket_windows(pts, win, between)
    elif omega_max is not None:
        top_w = _bracket_below(pts, omega_max, guess_arr, grid=isolate is None)
    else:
        assert n_modes is not None
        top_w = _bracket_lowest(pts, n_modes, omega_scale, guess_arr, grid=isolate is None)

    def wanted(jlo: np.ndarray) -> np.ndarray:
        return jlo < n_modes if n_modes is not None else np.ones(jlo.shape, bool)

    def in_scope(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        if win is None:
            return hi <= top_w
        return np.any((lo[:, None] >= win[None, :, 0] * (1 - 1e-15))
                      & (hi[:, None] <= win[None, :, 1] * (1 + 1e-15)), axis=1)

    if isolate is not None:
        return _isolate_compiled(pts, isolate, n_modes, win, omega_max, top_w, guess_arr,
                                 wanted, in_scope)
    # ---- 2. isolate, 3. polish, the proof: here, batched on ``evaluate`` -------------------
    _isolate(pts, wanted, in_scope, max_rounds, problems)
    lo, hi = pts.w[:-1], pts.w[1:]
    jlo, jhi = pts.j[:-1], pts.j[1:]
    active = wanted(jlo) & in_scope(lo, hi) & (jhi - jlo > 0)
    omegas, mult = _polish_brackets(pts, active, guess_arr, rel_tol, problems)
    if win is not None or omega_max is not None:
        limit, count = _proved_limit(pts, win, omega_max)
    elif active.any():
        last = np.flatnonzero(active)[-1]
        limit, count = float(hi[last]), int(jhi[last])
    else:
        limit, count = float(top_w), int(pts.j[np.searchsorted(pts.w, top_w)])
    return _result(pts, omegas, mult, limit, count, problems, pts.non_monotone)


def _between_guesses(win: np.ndarray, guess_arr: np.ndarray | None) -> np.ndarray:
    """Bracketing points between consecutive warm-start guesses inside the windows (rad/s):
    their geometric means."""
    if guess_arr is None:
        return np.zeros(0)
    g = guess_arr[np.any((guess_arr[:, None] > win[None, :, 0])
                         & (guess_arr[:, None] < win[None, :, 1]), axis=1)]
    return np.sqrt(g[:-1] * g[1:]) if g.size > 1 else np.zeros(0)


def _bracket_windows(pts: _Points, win: np.ndarray, between: np.ndarray) -> float:
    """Stage 1 for windows: J exactly at every window's ends (the proof needs them) and at
    ``between``; the top of the search (rad/s)."""
    pts.add(between, exact=win.ravel())
    inside = sum(int(pts.j[pts.w == b][0] - pts.j[pts.w == a][0]) for a, b in win)
    if inside > MAX_ROOTS:
        raise BridgeModalError(f"windows_hz: they hold {inside} modes; at most "
                               f"{MAX_ROOTS} in one solve")
    return float(win[-1, 1])


def _bracket_below(pts: _Points, omega_max: float, guess_arr: np.ndarray | None,
                   grid: bool) -> float:
    """Stage 1 up to ``omega_max`` (rad/s): J there, then points between the warm-start
    guesses below it, or (``grid``: no compiled isolation, which splits [0, ω_max] itself) a
    grid twice as fine as the roots; the top of the search (rad/s)."""
    pts.add(np.array([omega_max]))
    if pts.j[-1] > MAX_ROOTS:
        raise BridgeModalError(f"max_frequency_hz: {omega_max / (2 * np.pi):.6g} Hz "
                               f"holds {int(pts.j[-1])} modes; at most {MAX_ROOTS} in one "
                               "solve")
    if guess_arr is not None:
        g = guess_arr[guess_arr < omega_max]
        if g.size:
            pts.add(np.concatenate([[g[0] * 0.8], np.sqrt(g[:-1] * g[1:])]))
    elif grid:
        pts.add(_grid(omega_max, max(8, 2 * int(pts.j[-1]))))
    return omega_max


def _bracket_lowest(pts: _Points, n_modes: int, omega_scale: float,
                    guess_arr: np.ndarray | None, grid: bool) -> float:
    """Stage 1 for the ``n_modes`` lowest roots: around the warm-start guesses, then doubling
    from ``omega_scale`` (rad/s) until the count holds them, and (``grid``, cold) a grid below
    that; the top of the search (rad/s)."""
    if guess_arr is not None:
        g = guess_arr
        pts.add(np.concatenate([[g[0] * 0.8], np.sqrt(g[:-1] * g[1:]), [g[-1] * 1.02]]))
    while pts.j[-1] < n_modes:
        base = max(pts.w[-1], omega_scale)
        pts.add(base * 2.0 ** np.arange(1, 7))
        if pts.w[-1] > 1e12 * omega_scale:
            raise RuntimeError("count does not grow: no roots found")
    top_w = float(pts.w[np.argmax(pts.j >= n_modes)])
    if guess_arr is None and grid:
        # (The compiled isolation splits a bracket into as many pieces as it holds roots, one
        # evaluation at a time: the doubling points are start enough for it.)
        pts.add(_grid(top_w, max(8, 2 * n_modes)))
    return top_w


def _isolate(pts: _Points, wanted, in_scope, max_rounds: int, problems: list[str]) -> None:
    """Stage 2: multisect every wanted bracket that holds several roots (or starts at 0)
    until each holds one, or a repeated root narrower than MULTIPLE_ROOT_TOLERANCE."""
    rounds = 0
    while True:
        lo, hi = pts.w[:-1], pts.w[1:]
        jlo, jhi = pts.j[:-1], pts.j[1:]
        jump = jhi - jlo
        active = wanted(jlo) & in_scope(lo, hi) & (jump > 0)
        multi = active & (jump >= 2) & (hi - lo > MULTIPLE_ROOT_TOLERANCE * hi)
        at_zero = active & (lo == 0.0)
        need = multi | at_zero
        if not need.any():
            return
        rounds += 1
        if rounds > max_rounds:
            problems.append("isolation stopped at the round limit")
            return
        # Multisection: k interior points per bracket in one batch shrink it k+1-fold per
        # round; a round costs about the same whatever the batch size.
        k = np.minimum(4 * np.maximum(jump[need], 1) + 3, 15)
        new = [np.linspace(a, b, kk + 2)[1:-1] for a, b, kk in zip(lo[need], hi[need], k)]
        # Refinement must be free to approach a pole: vehicle modes cluster right next to it.
        pts.add(np.concatenate(new), keep_off_poles=False)


def _polish_brackets(pts: _Points, active: np.ndarray, guess_arr: np.ndarray | None,
                     rel_tol: float, problems: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Stage 3: each single root polished in its bracket (a repeated one is the middle of its
    tiny bracket); (roots rad/s ascending, each listed as often as its multiplicity; the
    multiplicities)."""
    lo, hi = pts.w[:-1], pts.w[1:]
    jump = pts.j[1:] - pts.j[:-1]
    roots: list[tuple[float, int]] = []
    singles = np.flatnonzero(active & (jump == 1))
    for k in np.flatnonzero(active & (jump >= 2)):
        roots.append((0.5 * (lo[k] + hi[k]), int(jump[k])))
    if singles.size:
        guess_for = None
        if guess_arr is not None:
            pos = np.searchsorted(guess_arr, lo[singles])
            cand = guess_arr[np.clip(pos, 0, guess_arr.size - 1)]
            inside = (cand > lo[singles]) & (cand < hi[singles])
            guess_for = np.where(inside, cand, np.nan)
        polished, failed = _polish(pts, singles, guess_for, rel_tol)
        for w in polished:
            roots.append((float(w), 1))
        if failed:
            problems.append(f"{failed} root(s) were finished by bisection on the count (F had "
                            "no sign change or its Newton iteration did not verify)")
    roots.sort()
    omegas = np.array([w for w, m in roots for _ in range(m)])
    mult = np.array([m for w, m in roots for _ in range(m)], dtype=np.int64)
    return omegas, mult


def _result(pts: _Points, omegas: np.ndarray, mult: np.ndarray, limit: float, count: int,
            problems: list[str], non_monotone: bool, complete: bool = True) -> RootSet:
    """The RootSet: verified if the count at ``limit`` equals the roots returned, the count
    never decreased, and every root found was returned."""
    if non_monotone:
        problems.append("the eigenvalue count decreased somewhere: ill-conditioned layout")
    verified = count == omegas.size and not non_monotone and complete
    return RootSet(omegas, mult, verified, limit, count, pts.n_evals, problems)


def _proved_limit(pts: _Points, win: np.ndarray | None, omega_max: float | None
                  ) -> tuple[float, int]:
    """The top of the proof (rad/s) and the number of roots the count puts below it: for
    windows, J(hi) − J(lo) summed over them (exactly those must have been returned); for a
    frequency limit, J there."""
    if win is not None:
        j_at = {float(w): int(j) for w, j in zip(pts.w, pts.j)}
        return float(win[-1, 1]), sum(j_at[float(b)] - j_at[float(a)] for a, b in win)
    assert omega_max is not None
    return float(omega_max), int(pts.j[np.searchsorted(pts.w, omega_max)])


def _isolated_roots(out: Isolated) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Roots (repeated ones repeated), their multiplicities and the notes of an isolation."""
    problems: list[str] = []
    if out.fallbacks:
        problems.append(f"{out.fallbacks} root(s) finished by bisection on the count alone (F "
                        "too noisy for the secant to converge, or a bracket at round-off)")
    if out.at_zero:
        problems.append(f"{out.at_zero} root(s) at ω = 0: the count holds a mode with ω² ≤ 0 "
                        "(a mechanism, or a vehicle singular to round-off)")
    if out.beyond_capacity:
        problems.append(f"{out.beyond_capacity} root(s) found but not returned")
    return (np.repeat(out.omegas, out.multiplicity),
            np.repeat(out.multiplicity, out.multiplicity), problems)


def _windows_compiled(evaluate: Evaluator, isolate: Callable[..., Isolated], win: np.ndarray,
                      between: np.ndarray, guess_arr: np.ndarray | None,
                      avoid: np.ndarray | None) -> RootSet:
    """Every root inside the windows ``win`` (rad/s, sorted, disjoint) when the kernel
    isolates: one batch at the window ends (taken exactly: the proof needs J there) and at
    ``between`` (points between the guesses, kept off the poles ``avoid``), then ``isolate``
    on every stretch of a window where the count steps. The same brackets and proof as the
    general path, without its bookkeeping (this is the node's re-solve)."""
    between = _off_poles(between, avoid)
    pos = np.unique(np.concatenate([win.ravel(), between]))
    pos = pos[pos > 0]
    ev = evaluate(pos)
    # ω = 0 heads the points as in _Points (J = 0; F is not used there).
    w = np.concatenate([[0.0], pos])
    j = np.concatenate([[0], ev.count])
    logf = np.concatenate([[np.nan], ev.log_abs_f])
    sign = np.concatenate([[0.0], ev.sign_f])
    ia, ib = np.searchsorted(w, win[:, 0]), np.searchsorted(w, win[:, 1])
    inside = int(np.sum(j[ib] - j[ia]))
    if inside > MAX_ROOTS:
        raise BridgeModalError(f"windows_hz: they hold {inside} modes; at most {MAX_ROOTS} "
                               "in one solve")
    in_window = np.zeros(w.size - 1, dtype=bool)
    for a, b in zip(ia, ib):
        in_window[a:b] = True
    k = np.flatnonzero(in_window & (j[1:] > j[:-1]))
    out = isolate(Evaluation(w[k], j[k], logf[k], sign[k]),
                  Evaluation(w[k + 1], j[k + 1], logf[k + 1], sign[k + 1]),
                  guess_arr if guess_arr is not None else np.zeros(0), 2 ** 62,
                  VERIFY_TOLERANCE, MULTIPLE_ROOT_TOLERANCE)
    omegas, mult, problems = _isolated_roots(out)
    non_monotone = bool(np.any(np.diff(j) < 0)) or out.non_monotone
    if non_monotone:
        problems.append("the eigenvalue count decreased somewhere: ill-conditioned layout")
    verified = inside == omegas.size and not non_monotone and not out.beyond_capacity
    return RootSet(omegas, mult, verified, float(win[-1, 1]), inside,
                   int(pos.size) + out.evaluations, problems)


def _isolate_compiled(pts: _Points, isolate: Callable[..., Isolated], n_modes: int | None,
                      win: np.ndarray | None, omega_max: float | None, top_w: float,
                      guess_arr: np.ndarray | None, wanted: Callable, in_scope: Callable
                      ) -> RootSet:
    """Stages 2 and 3 by ``isolate``, from the brackets of stage 1 in ``pts``, and the proof."""
    lo, hi = pts.w[:-1], pts.w[1:]
    jlo, jhi = pts.j[:-1], pts.j[1:]
    active = np.flatnonzero(wanted(jlo) & in_scope(lo, hi) & (jhi > jlo))
    a, b = active, active + 1

    def at(i: np.ndarray) -> Evaluation:
        return Evaluation(pts.w[i], pts.j[i], pts.logf[i], pts.sign[i])

    out = isolate(at(a), at(b), guess_arr if guess_arr is not None else np.zeros(0),
                  n_modes if n_modes is not None else 2 ** 62, VERIFY_TOLERANCE,
                  MULTIPLE_ROOT_TOLERANCE)
    pts.n_evals += out.evaluations
    omegas, mult, problems = _isolated_roots(out)
    if win is not None or omega_max is not None:
        limit, count = _proved_limit(pts, win, omega_max)
    elif out.omegas.size:
        limit, count = float(out.top_rad_s[-1]), int(out.count_at_top[-1])
    else:
        limit, count = float(top_w), int(pts.j[np.searchsorted(pts.w, top_w)])
    return _result(pts, omegas, mult, limit, count, problems,
                   pts.non_monotone or out.non_monotone, complete=not out.beyond_capacity)


def _polish(pts: _Points, brackets: np.ndarray, guesses: np.ndarray | None,
            rel_tol: float) -> tuple[np.ndarray, int]:
    """Polish one root in each bracket ``[w[k], w[k+1]]`` (indices into ``pts`` at call time);
    (the roots, rad/s; how many had to be finished by bisection on the count).

    Newton's method with the derivative of F from a second point close by, evaluated in the
    same batch (a round costs about the same for one point or two), with the Ehrlich–Aberth
    correction for the other roots polished alongside, and safeguarded by the bracket:
    a Newton step that would leave it is replaced by an Illinois (modified regula falsi) step on
    the bracket's end values, and every evaluation narrows the bracket. Values of F are carried
    as ln|F| and sign and only ratios are formed, so nothing overflows. The count has the last
    word (:meth:`_Polisher.verify`).
    """
    p = _Polisher(pts, brackets, guesses, rel_tol)
    for _ in range(200):
        act = np.flatnonzero(~p.done)
        if act.size == 0:
            break
        p.round(act)
    else:
        p.root[~p.done] = 0.5 * (p.a[~p.done] + p.b[~p.done])
    return p.verify()


class _Polisher:
    """The state of :func:`_polish`: each bracket's ends with their ln|F| and sign, the
    Illinois weights, the Newton iterates and their step sizes, the roots taken."""

    def __init__(self, pts: _Points, brackets: np.ndarray, guesses: np.ndarray | None,
                 rel_tol: float):
        self.pts, self.brackets, self.rel_tol = pts, brackets, rel_tol
        self.a = pts.w[brackets].copy()
        self.b = pts.w[brackets + 1].copy()
        self.sa = pts.sign[brackets].copy()
        self.sb = pts.sign[brackets + 1].copy()
        self.la = pts.logf[brackets].copy()
        self.lb = pts.logf[brackets + 1].copy()
        n = self.a.size
        self.no_change = ~(self.sa * self.sb < 0)
        self.a0, self.b0 = self.a.copy(), self.b.copy()     # the brackets the count proved
        self.done = self.no_change.copy()
        self.wa = np.zeros(n)        # Illinois: ln of the factor applied to a retained end
        self.wb = np.zeros(n)
        self.last = np.zeros(n, dtype=np.int8)
        x = self.falsi(np.arange(n))
        if guesses is not None:
            x = np.where(np.isfinite(guesses) & (guesses > self.a) & (guesses < self.b),
                         guesses, x)
        self.x = x
        self.root = x.copy()
        self.hrel = np.full(n, 1e-7)
        self.newton_ok = np.ones(n, dtype=bool)      # quartiles only once Newton has failed

    def falsi(self, idx: np.ndarray) -> np.ndarray:
        """The Illinois (weighted regula falsi) point of brackets ``idx`` (the middle where
        it falls outside)."""
        a, b, la, lb, wa, wb = self.a, self.b, self.la, self.lb, self.wa, self.wb
        ref = np.maximum(la[idx] + wa[idx], lb[idx] + wb[idx])
        fa = self.sa[idx] * np.exp(la[idx] + wa[idx] - ref)
        fb = self.sb[idx] * np.exp(lb[idx] + wb[idx] - ref)
        with np.errstate(all="ignore"):
            x = b[idx] - fb * (b[idx] - a[idx]) / (fb - fa)
        ok = np.isfinite(x) & (x > a[idx]) & (x < b[idx])
        return np.where(ok, x, 0.5 * (a[idx] + b[idx]))

    def _narrow(self, act: np.ndarray, xa: np.ndarray, h: np.ndarray, slow: np.ndarray,
                quart: np.ndarray, ev) -> None:
        """Narrow the brackets with every evaluated point that falls inside them (point
        groups with distinct owners, applied in turn: x, x + h, then each quartile), and keep
        the Illinois books: an end that stays put twice running has its value halved."""
        n, ns = act.size, slow.size
        a, b = self.a, self.b
        a_old = a[act].copy()
        groups = [(act, xa, slice(0, n)), (act, xa + h, slice(n, 2 * n))]
        groups += [(slow, quart[q::3], slice(2 * n + q, 2 * n + 3 * ns, 3)) for q in range(3)]
        for own, xs, sl in groups:
            ss, ls = ev.sign_f[sl], ev.log_abs_f[sl]
            inside = (a[own] < xs) & (xs < b[own]) & (ss != 0)
            left = inside & (ss == self.sa[own])
            right = inside & ~left
            a[own[left]], self.la[own[left]] = xs[left], ls[left]
            b[own[right]], self.lb[own[right]], self.sb[own[right]] = \
                xs[right], ls[right], ss[right]
        moved_a = a[act] != a_old
        wa, wb, last = self.wa, self.wb, self.last
        wa[act] = np.where(moved_a, 0.0, np.where(last[act] == 2, wa[act] - np.log(2), wa[act]))
        wb[act] = np.where(~moved_a, 0.0, np.where(last[act] == 1, wb[act] - np.log(2), wb[act]))
        last[act] = np.where(moved_a, 1, 2)

    def round(self, act: np.ndarray) -> None:
        """One Newton–Aberth round on the brackets ``act`` still open."""
        xa = self.x[act]
        h = self.hrel[act] * xa
        n = act.size
        # Where Newton failed last round, three quartile points of the bracket ride along in
        # the same batch: the bracket then shrinks at least fourfold per round.
        slow = act[~self.newton_ok[act]]
        a, b = self.a, self.b
        quart = (a[slow, None] + (b[slow] - a[slow])[:, None] * np.array([0.25, 0.5, 0.75])
                 ).ravel()
        ev = self.pts._evaluate(np.concatenate([xa, xa + h, quart]))
        self.pts.n_evals += 2 * n + quart.size
        s0, s1 = ev.sign_f[:n], ev.sign_f[n:2 * n]
        l0, l1 = ev.log_abs_f[:n], ev.log_abs_f[n:2 * n]
        exact = s0 == 0
        self._narrow(act, xa, h, slow, quart, ev)
        with np.errstate(all="ignore"):
            ratio = s0 * s1 * np.exp(l1 - l0)            # F(x+h) / F(x)
            newton = -h / (ratio - 1.0)                  # Newton: −F/F'
            # Ehrlich–Aberth: divide out the other roots being polished, so a cluster of
            # close roots (identical vehicles) converges as fast as an isolated one.
            others = _aberth_sums(xa, act, self.x)
            step = newton / (1.0 + newton * others)
        xn = xa + step
        aa, bb = a[act], b[act]
        ok = np.isfinite(xn) & (xn > aa) & (xn < bb)
        self.newton_ok[act] = ok
        xn = np.where(ok, xn, self.falsi(act))
        # Done when the plain Newton step is below 10·rel_tol — or, earlier, when the error
        # left after this step is sure to be far below VERIFY_TOLERANCE: the verification
        # probes at root·(1 ± VERIFY_TOLERANCE) then bracket the root and the secant between
        # them (verify) finishes it. That error is about r²·x·|F''/2F'|, and |F''/2F'| is at
        # most ~(roots nearby)/(distance to them); no other root lies in the bracket the count
        # proved, so its distance from x bounds that distance from below. Judged on the plain
        # step, i.e. F itself is ~0 here: the Aberth step is also tiny when two estimates sit
        # on one another, which proves nothing.
        r = np.abs(newton) / xa
        room = np.minimum(xa - self.a0[act], self.b0[act] - xa) / xa
        early = (r <= SECANT_READY) & (r * r <= EARLY_MARGIN * VERIFY_TOLERANCE * room)
        conv = np.isfinite(step) & ((r <= 10 * self.rel_tol) | early)
        tight = (bb - aa) <= self.rel_tol * bb
        fin = conv | tight | exact
        self.root[act] = np.where(exact, xa, np.where(conv, np.clip(xa + step, aa, bb),
                                                      np.where(tight, 0.5 * (aa + bb), xn)))
        self.done[act[fin]] = True
        self.x[act] = xn
        with np.errstate(all="ignore"):
            hr = np.clip(1e-3 * np.abs(step) / xa, 1e-11, 1e-7)
        self.hrel[act] = np.where(np.isfinite(hr), hr, 1e-7)

    def verify(self) -> tuple[np.ndarray, int]:
        """The count has the last word: a root is accepted only if J steps up across it.
        Newton can be fooled where F is noisy (ill-conditioned blocks) and a step looks
        converged; those roots, and brackets without a sign change, are finished by bisection
        on J. (The roots; how many were.)"""
        pts, brackets, root = self.pts, self.brackets, self.root
        lo_count = pts.j[brackets]
        probe = np.concatenate([root * (1 - VERIFY_TOLERANCE), root * (1 + VERIFY_TOLERANCE)])
        ev = pts._evaluate(probe)
        pts.n_evals += probe.size
        m = root.size
        good = (ev.count[:m] == lo_count) & (ev.count[m:] == lo_count + 1)
        # The count has proved the root lies between the two probes; where F changes sign
        # between them too, their secant puts it within ~(probe gap)²·|F''/F'| of the root,
        # far below rel_tol for any F that is smooth on a 2e-10 interval.
        s_lo, s_hi = ev.sign_f[:m], ev.sign_f[m:]
        straddle = good & (s_lo * s_hi < 0)
        with np.errstate(all="ignore"):
            ratio = np.exp(ev.log_abs_f[m:] - ev.log_abs_f[:m])     # |F(hi)| / |F(lo)|
            sec = probe[:m] + (probe[m:] - probe[:m]) / (1.0 + ratio)
        ok = straddle & np.isfinite(sec) & (sec >= probe[:m]) & (sec <= probe[m:])
        root = np.where(ok, sec, root)
        bad = np.flatnonzero(~good | self.no_change)
        if bad.size:
            root[bad] = _multisect_on_count(pts, np.minimum(self.a[bad], pts.w[brackets[bad]]),
                                            np.maximum(self.b[bad], pts.w[brackets[bad] + 1]),
                                            lo_count[bad], self.rel_tol)
        return root, int(bad.size)


def _multisect_on_count(pts: _Points, lo: np.ndarray, hi: np.ndarray, j_lo: np.ndarray,
                        rel_tol: float) -> np.ndarray:
    """Narrow one-root brackets on the count alone, all at once, 16-fold per round."""
    lo, hi = lo.astype(float).copy(), hi.astype(float).copy()
    lo = np.maximum(lo, 0.0)
    frac = np.arange(1, 16) / 16.0
    while True:
        act = np.flatnonzero(hi - lo > rel_tol * hi)
        if act.size == 0:
            return 0.5 * (lo + hi)
        grid = lo[act, None] + (hi[act] - lo[act])[:, None] * frac[None, :]
        ev = pts._evaluate(grid.ravel())
        pts.n_evals += grid.size
        above = ev.count.reshape(grid.shape) > j_lo[act, None]
        first = np.argmax(above, axis=1)              # first point above the root
        has = above.any(axis=1)
        new_hi = np.where(has, grid[np.arange(act.size), first], hi[act])
        new_lo = np.where(has & (first > 0), grid[np.arange(act.size), np.maximum(first - 1, 0)],
                          np.where(has, lo[act], grid[:, -1]))
        lo[act], hi[act] = new_lo, new_hi
