"""Identification on bridges nobody tuned it for: seeded random bridges (1–4 spans, 18–55 m,
random EI, m and sensor positions; ``twin/unseen.py``), simulated by the twin, scored against
the exact solver's modes. The study over more seeds is ``bench/oma_unseen.py`` (docs/oma.md)."""

from __future__ import annotations

import pytest

from bridge_modal import oma, twin
from bridge_modal.twin import unseen
from conftest import ROOT

CLASSES = str(ROOT / "config" / "vehicle_classes.yaml")


@pytest.fixture(scope="module")
def records():
    out = {}
    for traffic, seeds in (("flow", range(4)), ("park", range(2))):
        for seed in seeds:
            run = twin.load_run(unseen.unseen_run(seed, traffic, CLASSES))
            out[(traffic, seed)] = (run, twin.simulate(run), unseen.truth(run))
    return out


def test_the_unseen_bridges_are_varied(records):
    spans = {len(run.bridge.spans) for run, _, _ in records.values()}
    assert len(spans) >= 3                                       # 1, 2 and 4 spans here
    assert all(len(t.frequencies_hz) >= 2 for _, _, t in records.values())


def test_flowing_traffic_model_guided_finds_the_modes_the_sensors_see(records):
    scores = []
    for (traffic, _), (run, resp, t) in records.items():
        if traffic == "flow":
            modes = oma.identify(resp.acceleration_m_s2, run.sample_rate_hz,
                                 guide=oma.Guide(t.bare_hz, t.shapes))
            scores.append(unseen.score([m.frequency_hz for m in modes], t))
            # Each mode the model guided names its bare mode; the others name none.
            assert all(m.bare_mode is None or m.bare_mode >= 1 for m in modes)
    assert unseen.share(scores) >= 0.9
    assert max(s.spurious for s in scores) <= 1


def test_defaults_without_a_model(records):
    flow, park = [], []
    for (traffic, _), (run, resp, t) in records.items():
        modes = oma.identify(resp.acceleration_m_s2, run.sample_rate_hz)
        s = unseen.score([m.frequency_hz for m in modes], t)
        (flow if traffic == "flow" else park).append(s)
        # A number for every std, or the reason it has none.
        assert all((m.frequency_std_hz == m.frequency_std_hz) != bool(m.frequency_std_reason)
                   for m in modes)
    assert unseen.share(flow) >= 0.8
    assert unseen.share(park) >= 0.95
    assert sum(s.spurious for s in flow + park) <= len(flow + park)


def test_koma_covssi_agrees_on_the_parked_records(records):
    # koma-python, the outside oracle, on the same records: its stable poles (its own SSI-cov
    # and stability criteria, one band, lags of one second) near each bridge mode our defaults
    # found. bench/oma_unseen.py over 12 bridges: median 0.05 %, worst 0.44 % (parked).
    koma_oma = pytest.importorskip("koma.oma")
    import numpy as np
    diffs = []
    for (traffic, _), (run, resp, t) in records.items():
        if traffic != "park":
            continue
        fs = run.sample_rate_hz
        lam, phi, order = koma_oma.covssi(resp.acceleration_m_s2, fs, 100, np.arange(2, 101, 2),
                                          showinfo=False)
        lam_s, *_ = koma_oma.find_stable_poles(
            lam, phi, order, 3, stabcrit={"freq": 0.01, "damping": 0.1, "mac": 0.05},
            valid_range={"freq": [2 * np.pi * 0.5, 2 * np.pi * 20.0], "damping": [0, 0.1]})
        fk = np.abs(lam_s) / (2 * np.pi)
        ours = [m.frequency_hz for m in oma.identify(resp.acceleration_m_s2, fs)]
        for ft in t.frequencies_hz:
            mine = [f for f in ours if abs(f / ft - 1) <= 0.015]
            near = fk[np.abs(fk / ft - 1) <= 0.015]
            if mine and near.size >= 5:
                diffs.append(abs(mine[0] / float(np.median(near)) - 1))
    assert len(diffs) >= 0.8 * sum(len(t.frequencies_hz) for (tr, _), (_, _, t) in
                                   records.items() if tr == "park")
    assert np.median(diffs) < 0.003 and max(diffs) < 0.01
