"""One twin run from start to end: build the deck and the vehicles, integrate, digitise.

The sensors see the deck through the same modal basis (w and ẅ at their x); the digitiser
low-passes at the integration rate (Butterworth, order 8, at 0.4·fs, started in its steady
state so the static sag at t = 0 is no transient), keeps every n-th sample, and adds white
noise of the given density (σ = density·√(fs/2)). Random streams (road, ambient, sensor noise)
are drawn from independent children of the run's seed, so changing one does not change the
others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.signal

from bridge_modal.errors import BridgeModalError
from bridge_modal.twin.deck import DeckModes, build_deck
from bridge_modal.twin.excitation import AmbientLoad, road_profiles
from bridge_modal.twin.run import TwinRun, TwinVehicle
from bridge_modal.twin import vbi

#: Steps integrated per call of the step loop (bounds memory; progress is reported per chunk).
CHUNK_STEPS = 4096
#: Fewest deck modes kept per span.
MODES_PER_SPAN = 12
#: Anti-alias filter: order and cut-off as a fraction of the sample rate.
AA_ORDER, AA_CUTOFF = 8, 0.4


@dataclass(frozen=True)
class TwinResponse:
    """What a run's sensors recorded, and what drove them.

    Attributes:
        t_s: sample times (s), (n,).
        sensor_names, sensor_x_m: the sensors and their positions (m), (k,).
        acceleration_m_s2: vertical deck acceleration at each sensor (m/s², up), (n, k).
        deflection_m: vertical deck deflection at each sensor (m, up; from the deck under its
            own weight), (n, k).
        temperature_c: deck temperature (°C), (n,).
        stiffness_scale: EI(T)/EI_ref (1), (n,).
        damage_loss: EI loss of each damage stretch (1), (n, zones).
        energy_j: mechanical energy of deck and vehicles on the road (J), (n,).
        vehicles: the run's vehicles (with their speeds).
        bare_frequencies_hz: the retained bare-deck modes of the FE model (Hz).
        time_step_s: integration step (s).
        element_length_m: largest deck element (m).
        kernel: "compiled" or "numpy".
    """

    t_s: np.ndarray
    sensor_names: tuple[str, ...]
    sensor_x_m: np.ndarray
    acceleration_m_s2: np.ndarray
    deflection_m: np.ndarray
    temperature_c: np.ndarray
    stiffness_scale: np.ndarray
    damage_loss: np.ndarray
    energy_j: np.ndarray
    vehicles: tuple[TwinVehicle, ...]
    bare_frequencies_hz: np.ndarray
    time_step_s: float
    element_length_m: float
    kernel: str

    @property
    def sample_rate_hz(self) -> float:
        """Output sample rate (Hz)."""
        return float(1.0 / (self.t_s[1] - self.t_s[0])) if self.t_s.size > 1 else math.nan

    @property
    def vehicle_ids(self) -> tuple[str, ...]:
        """Vehicle ids, in the order of :meth:`vehicle_x_m` columns."""
        return tuple(v.id for v in self.vehicles)

    def vehicle_x_m(self, t_s: np.ndarray | None = None) -> np.ndarray:
        """x of every vehicle's wheel 1 (m) at times ``t_s`` (default the sample times),
        (len(t), vehicles). Vehicles drive at constant speed."""
        t = self.t_s if t_s is None else np.asarray(t_s, float)
        x0 = np.array([v.vehicle.x for v in self.vehicles])
        sp = np.array([v.speed_m_s for v in self.vehicles])
        return x0[None, :] + np.outer(t, sp)


def _deck_for(run: TwinRun) -> DeckModes:
    # Every mode the sensors can see (up to fs), and at least MODES_PER_SPAN per span: the
    # truncated modes' share of a wheel's static deflection falls as 1/N³ (about 1e-4 at 12).
    top = run.bridge_modes_up_to_hz or run.sample_rate_hz
    return build_deck(run.bridge, modes_up_to_hz=top, element_length_m=run.element_length_m,
                      damage_stretches_m=[(d.x0_m, d.x1_m) for d in run.damage],
                      min_modes=MODES_PER_SPAN * len(run.bridge.spans))


def time_step(run: TwinRun, deck: DeckModes) -> float:
    """The run's integration step (s): as given, or by :func:`vbi.choose_time_step`."""
    if run.time_step_s is not None:
        return run.time_step_s
    f1 = float(deck.omega_rad_s[0] / (2 * math.pi))
    band = run.accurate_up_to_hz or min(AA_CUTOFF * run.sample_rate_hz, 3.0 * f1)
    return vbi.choose_time_step(run.sample_rate_hz, band)


def simulate(run: TwinRun, *, kernel: str = "auto",
             progress: Callable[[int, int], None] | None = None) -> TwinResponse:
    """Integrate ``run`` and return what its sensors recorded.

    Args:
        run: a validated run (:func:`bridge_modal.twin.load_run`).
        kernel: "auto" (compiled if built), "compiled" or "numpy" (the reference loop).
        progress: called as ``progress(steps_done, steps_total)`` after each chunk.
    """
    if kernel not in ("auto", "compiled", "numpy"):
        raise BridgeModalError(f"kernel: expected auto, compiled or numpy, got {kernel!r}")
    if kernel != "numpy" and vbi.KERNEL == "missing":
        raise BridgeModalError("twin: the compiled step loop (bridge_modal/twin/_vbikernel) is "
                               "not built or is stale; build it with `make install`, or ask "
                               "for the slower numpy reference (kernel numpy, or "
                               "BRIDGE_MODAL_KERNEL=numpy)")
    if kernel == "compiled" and vbi.KERNEL != "compiled":
        raise BridgeModalError("kernel: the compiled step loop is not built (setup.py build_ext)")
    use_c = kernel != "numpy" and vbi.KERNEL == "compiled"
    deck = _deck_for(run)
    dt = time_step(run, deck)
    fs = run.sample_rate_hz
    sub = int(round(1.0 / (fs * dt)))
    n_steps = int(round(run.duration_s / dt))
    seeds = np.random.SeedSequence(run.seed).spawn(3)
    rng_road, rng_amb, rng_noise = (np.random.default_rng(s) for s in seeds)
    L = run.deck_length_m
    wb_max = max([tv.vehicle.wheelbase for tv in run.vehicles], default=0.0)
    road = road_profiles(run.roughness, -run.approach_m - wb_max - 1.0,
                         L + run.approach_m + wb_max + 1.0, 2, rng_road)
    veh = vbi.vehicle_set(run.vehicles, dt, n_steps, L, run.approach_m, run.gravity)
    zeta = np.array(run.damping_ratio + (run.damping_ratio[-1],) * deck.n_modes)[:deck.n_modes]
    sx = np.array([s.x_m for s in run.sensors])
    sys = vbi.System(deck, veh, road, zeta, dt, sx)

    t_all = np.arange(n_steps + 1) * dt
    temp, scale, dmg = _environment(run, t_all)
    modal_forces = _ambient_forces(run, deck, dt, rng_amb)
    st = sys.initial_state(modal_forces(0, 1)[0], float(scale[0]), dmg[0],
                           rest=run.initial_state == "rest")
    step = vbi.CompiledSteps(sys, st) if use_c else None
    out_acc, out_defl, out_e = _integrate(run, sys, st, step, modal_forces, scale, dmg,
                                          n_steps, sub, progress)
    if not (np.all(np.isfinite(out_acc)) and np.all(np.isfinite(out_defl))):
        raise BridgeModalError("twin: the response is not finite (an input far outside the "
                               "physical range?)")
    n_out, k = out_acc.shape
    na = run.noise.acceleration_m_s2_per_sqrt_hz
    nd = run.noise.deflection_m_per_sqrt_hz
    noise = rng_noise.standard_normal((2, n_out, k))
    out_acc += na * math.sqrt(fs / 2.0) * noise[0]
    out_defl += nd * math.sqrt(fs / 2.0) * noise[1]
    t_out = np.arange(n_out) / fs
    picked = np.arange(n_out) * sub
    return TwinResponse(
        t_s=t_out, sensor_names=tuple(s.name for s in run.sensors), sensor_x_m=sx,
        acceleration_m_s2=out_acc, deflection_m=out_defl, temperature_c=temp[picked],
        stiffness_scale=scale[picked], damage_loss=dmg[picked], energy_j=out_e,
        vehicles=run.vehicles, bare_frequencies_hz=deck.omega_rad_s / (2 * math.pi),
        time_step_s=dt, element_length_m=deck.element_length_m,
        kernel="compiled" if use_c else "numpy")


def _environment(run: TwinRun, t_all: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """At every step time ``t_all`` (s): the deck temperature (°C), the EI scale it gives,
    and each damage's loss (steps, damages)."""
    temp = run.temperature.temperature_c(t_all)
    scale = run.temperature.stiffness_scale(temp)
    if not np.all(scale > 0):
        raise BridgeModalError("temperature: EI(T) falls to zero or below during the run")
    dmg = np.stack([d.loss_at(t_all) for d in run.damage], 1) if run.damage else \
        np.zeros((t_all.size, 0))
    return temp, scale, dmg


def _ambient_forces(run: TwinRun, deck, dt: float, rng: np.random.Generator
                    ) -> Callable[[int, int], np.ndarray]:
    """``forces(n0, m)``: the ambient load's modal forces for steps n0 … n0+m−1 (N), (m,
    modes); zero without an ambient load."""
    n_modes = deck.n_modes
    if run.ambient is None or not run.ambient.force_psd_n2_per_hz > 0:
        return lambda n0, m: np.zeros((m, n_modes))
    L = run.deck_length_m
    px = L * (np.arange(run.ambient.points) + 0.5) / run.ambient.points
    amb = AmbientLoad(px, run.ambient.force_psd_n2_per_hz, run.ambient.band_hz,
                      run.ambient.end_s, dt, rng)
    phi_amb = deck.shapes_at(px)
    return lambda n0, m: amb.forces(n0, m) @ phi_amb


def _integrate(run: TwinRun, sys, st, step, modal_forces: Callable[[int, int], np.ndarray],
               scale: np.ndarray, dmg: np.ndarray, n_steps: int, sub: int,
               progress: Callable[[int, int], None] | None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step the coupled system from state ``st`` in chunks (``step``: the compiled loop, or
    None for the numpy one), anti-aliased when the run asks, and keep every ``sub``-th
    sample: (accelerations m/s², deflections m, (samples, sensors); energy J, (samples,))."""
    fs = run.sample_rate_hz
    k = sys.Ps.shape[0]
    acc0, defl0 = sys.Ps @ st.qdd, sys.Ps @ st.q
    on0 = np.flatnonzero(sys.veh.n_on == 0)
    e0 = sys.energy(st, on0, 0.0, float(scale[0]), dmg[0])
    n_out = n_steps // sub + 1
    out_acc = np.empty((n_out, k))
    out_defl = np.empty((n_out, k))
    out_e = np.empty(n_out)
    if run.anti_alias:
        sos = scipy.signal.butter(AA_ORDER, AA_CUTOFF * fs, fs=fs * sub, output="sos")
        zi0 = scipy.signal.sosfilt_zi(sos)
        zi_a = zi0[:, :, None] * acc0[None, None, :]
        zi_d = zi0[:, :, None] * defl0[None, None, :]
    out_acc[0], out_defl[0], out_e[0] = acc0, defl0, e0
    done = 0
    while done < n_steps:
        m = min(CHUNK_STEPS, n_steps - done)
        Q = modal_forces(done + 1, m)
        acc = np.empty((m, k))
        defl = np.empty((m, k))
        en = np.empty(m)
        rows = slice(done + 1, done + 1 + m)
        if step is not None:
            step(Q, scale[rows], dmg[rows], acc, defl, en)
        else:
            vbi.steps_numpy(sys, st, Q, scale[rows], dmg[rows], acc, defl, en)
        if run.anti_alias:
            acc, zi_a = scipy.signal.sosfilt(sos, acc, axis=0, zi=zi_a)
            defl, zi_d = scipy.signal.sosfilt(sos, defl, axis=0, zi=zi_d)
        idx = np.arange(done + 1, done + 1 + m)
        keep = idx % sub == 0
        out_rows = idx[keep] // sub
        out_acc[out_rows], out_defl[out_rows], out_e[out_rows] = acc[keep], defl[keep], en[keep]
        done += m
        if progress is not None:
            progress(done, n_steps)
    return out_acc, out_defl, out_e
