"""``bridge-modal simulate``: a twin run to a bag (and a picture).

Writes ``DIR/run.mcap`` (``workflows/twin_bag.py``) and, with ``--plot``, ``DIR/run.png``: the
acceleration time history of every sensor, and the spectrogram of the liveliest sensor with the
exact solver's loaded bridge frequencies of each moment drawn over it. Files are written under
a temporary name and renamed when complete, so an interrupted run leaves no half file; an
existing output is never replaced unless ``overwrite`` is given.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from bridge_modal.errors import BridgeModalError
from bridge_modal.workflows.twin_bag import write_twin_bag
from bridge_modal.twin import load_run, simulate
from bridge_modal.twin.model_view import loaded_frequencies
from bridge_modal.twin.run import TwinRun
from bridge_modal.twin.simulate import TwinResponse


def _target(path: Path, overwrite: bool) -> Path:
    if path.exists() and not overwrite:
        raise BridgeModalError(f"--out: {str(path)!r} exists; choose another folder or pass "
                               "--overwrite")
    return path.with_name(f".{path.name}.partial-{os.getpid()}")


def simulate_to_folder(run_path: str, out_dir: str, *, plot: bool = False,
                       overwrite: bool = False, show_progress: bool = True) -> dict:
    """Simulate the run file ``run_path`` into ``out_dir``; returns a summary dict."""
    from tqdm import tqdm
    out = Path(out_dir)
    bag_path, png_path = out / "run.mcap", out / "run.png"
    # The outputs are checked before anything long (loading a run draws its random traffic).
    tmp_bag = _target(bag_path, overwrite)
    tmp_png = _target(png_path, overwrite) if plot else None
    run = load_run(run_path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BridgeModalError(f"--out: cannot create {str(out)!r}: {exc.strerror}") from None
    total_s = run.duration_s
    with tqdm(total=round(total_s), unit="s", desc="simulate", disable=not show_progress or None,
              leave=False) as bar:
        def tick(done: int, steps: int) -> None:
            bar.update(round(total_s * done / steps) - bar.n)
        resp = simulate(run, progress=tick)
    try:
        with tqdm(total=resp.t_s.size, unit="sample", desc="write bag", leave=False,
                  disable=not show_progress or None) as bar:
            def tick2(done: int, total: int) -> None:
                bar.update(done - bar.n)
            count = write_twin_bag(tmp_bag, run, resp, source=str(run_path), progress=tick2)
        os.replace(tmp_bag, bag_path)
        if tmp_png is not None:
            plot_run(run, resp, tmp_png)
            os.replace(tmp_png, png_path)
    finally:
        for p in (tmp_bag, tmp_png):
            if p is not None and p.exists():
                p.unlink()
    return {"bag": str(bag_path), "messages": count, "png": str(png_path) if plot else None,
            "samples": int(resp.t_s.size), "time_step_s": resp.time_step_s,
            "bare_frequencies_hz": resp.bare_frequencies_hz[:5].tolist()}


def plot_run(run: TwinRun, resp: TwinResponse, path: str | os.PathLike, modes: int = 5) -> None:
    """Time histories and a spectrogram with the exact loaded frequencies over it (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import scipy.signal

    fs = run.sample_rate_hz
    acc = resp.acceleration_m_s2 - resp.acceleration_m_s2.mean(axis=0)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7.5), sharex=True,
                                   gridspec_kw={"height_ratios": [1, 1.6]})
    for j, name in enumerate(resp.sensor_names):
        ax1.plot(resp.t_s, acc[:, j], lw=0.5, label=f"{name} (x = {resp.sensor_x_m[j]:g} m)")
    ax1.set_ylabel("acceleration (m/s²)")
    ax1.legend(loc="upper right", fontsize=7, ncol=min(5, len(resp.sensor_names)))
    ax1.set_title(run.description or "twin run", fontsize=10)
    j = int(np.argmax(acc.std(axis=0)))
    nper = int(min(acc.shape[0] // 4, max(64, 2 ** round(np.log2(fs * 10)))))
    f, t, S = scipy.signal.spectrogram(acc[:, j], fs=fs, nperseg=nper, noverlap=nper * 7 // 8)
    fmax = min(0.4 * fs, 1.5 * resp.bare_frequencies_hz[min(modes, resp.bare_frequencies_hz.size)
                                                      - 1])
    keep = f <= fmax
    ax2.pcolormesh(t, f[keep], 10 * np.log10(S[keep] + 1e-30), shading="auto", cmap="viridis")
    times = np.linspace(0.0, run.duration_s, int(min(200, max(20, run.duration_s))))
    exact = loaded_frequencies(run, times, modes)
    for k in range(exact.shape[1]):
        ax2.plot(times, exact[:, k], color="w", lw=1.0, ls="--",
                 label="exact loaded bridge frequencies" if k == 0 else None)
    ax2.set_ylim(0, fmax)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel(f"frequency (Hz), sensor {resp.sensor_names[j]}")
    ax2.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
