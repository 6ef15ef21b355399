"""Energy arithmetic: the seed's 23.6 pJ per spike, Loihi op counts, fp32 baseline, radio."""

from __future__ import annotations

import numpy as np
import pytest

import neuroedge as ne
from neuroedge.energy import EnergyModel, energy_report

BASE = dict(N=30, Nb=30, m=1, nx=2, steps=1000, substeps=10, learn_substeps=0,
            basis_input="rate", bytes_total=0)


@pytest.mark.parametrize("spikes, pJ", [(0, 0.0), (1, 23.6), (1444, 3.4078e4),
                                        (4704, 1.110e5)])
def test_spike_energy_is_23_6_pJ_per_spike(spikes, pJ):
    rep = energy_report(EnergyModel(), **{**BASE, "spikes": spikes})
    assert rep["energy_pJ"] == pytest.approx(23.6 * spikes, rel=1e-12)
    # the seed's own figures (section 4.1 and abstract), to their printed precision
    assert rep["energy_pJ"] == pytest.approx(pJ, rel=5e-4)


def test_seed_numbers_to_the_printed_digits():
    e1 = energy_report(EnergyModel(), **{**BASE, "spikes": 1444})["energy_pJ"]
    e2 = energy_report(EnergyModel(), **{**BASE, "spikes": 4704})["energy_pJ"]
    assert f"{e1:.4e}" == "3.4078e+04"
    assert f"{e2:.3e}" == "1.110e+05"
    # 0.3 %: 4704 spikes of 50 neurons x 36,000 steps is a spike-capacity ratio
    assert 4704 / (50 * 36_000) == pytest.approx(0.0026, abs=1e-4)


@pytest.mark.parametrize("J_per_bit", [5e-8, 2e-6, 1e-9])
@pytest.mark.parametrize("nbytes", [0, 19, 1415, 123_456])
def test_radio_energy_is_bytes_times_8_times_J_per_bit(nbytes, J_per_bit):
    rep = energy_report(EnergyModel(radio_J_per_bit=J_per_bit),
                        **{**BASE, "spikes": 10, "bytes_total": nbytes})
    assert rep["energy_radio_J"] == pytest.approx(nbytes * 8 * J_per_bit, rel=1e-12, abs=0)
    assert rep["energy_radio_pJ"] == pytest.approx(nbytes * 8 * J_per_bit * 1e12, rel=1e-12)
    assert rep["radio_J_per_bit"] == J_per_bit


def test_loihi_and_conventional_by_hand_rate_basis():
    # N = 2 neurons, Nb = 3 basis functions, m = 1, 4 steps of 2 sub-steps, 5 spikes,
    # learning at 3 sub-steps.
    rep = energy_report(EnergyModel(), spikes=5, N=2, Nb=3, m=1, nx=2, steps=4, substeps=2,
                        learn_substeps=3, basis_input="rate", bytes_total=0)
    # synaptic ops: each spike over N fast + Nb basis synapses = 5 x 5 = 25; the graded
    # slow input N x Nb = 6 every sub-step (8) = 48  ->  73
    assert rep["loihi_synaptic_ops"] == 73
    assert rep["loihi_synaptic_updates"] == 18  # 3 learning sub-steps x 6 synapses
    # 73 x 23.6 + 18 x 120 + 5 x 81 (active) + (2 x 8 - 5) x 52 (inactive) + 5 x 1.7 (tile)
    assert rep["energy_loihi_ops_pJ"] == pytest.approx(
        1722.8 + 2160.0 + 405.0 + 572.0 + 8.5, rel=1e-12)
    # dense fp32 per sub-step: readout m N = 2, D^T e N m = 2, recurrence N^2 = 4, leak N = 2,
    # slow input N Nb = 6, basis M^T r N Nb = 6 and 3 tanh x 10 = 30  ->  52 per sub-step;
    # 8 sub-steps = 416, plus 3 learning sub-steps x 6 = 18  ->  434 MACs x 4.6 pJ
    assert rep["conventional_macs"] == 434
    assert rep["energy_conventional_pJ"] == pytest.approx(434 * 4.6, rel=1e-12)
    assert rep["spike_energy_over_conventional"] == pytest.approx(5 * 23.6 / (434 * 4.6))


def test_loihi_and_conventional_by_hand_state_basis():
    rep = energy_report(EnergyModel(), spikes=5, N=2, Nb=3, m=1, nx=2, steps=4, substeps=2,
                        learn_substeps=3, basis_input="state", bytes_total=0)
    # spikes over N fast synapses only (5 x 2 = 10); slow input once per control step: 4 x 6
    assert rep["loihi_synaptic_ops"] == 34
    assert rep["energy_loihi_ops_pJ"] == pytest.approx(
        34 * 23.6 + 18 * 120 + 5 * 81 + 11 * 52 + 5 * 1.7, rel=1e-12)
    # per sub-step 2 + 2 + 4 + 2 + 6 = 16 -> 128, + 18 learning, + per step the basis
    # nx Nb = 6 and 3 tanh = 30 -> 4 x 36 = 144  ->  290
    assert rep["conventional_macs"] == 290
    assert rep["energy_conventional_pJ"] == pytest.approx(290 * 4.6, rel=1e-12)


def test_energy_model_figures_are_the_documented_ones():
    e = EnergyModel()
    assert (e.pJ_per_spike, e.loihi_syn_spike_op, e.loihi_syn_update) == (23.6, 23.6, 120.0)
    assert (e.loihi_neuron_inactive, e.loihi_neuron_active, e.loihi_tile_spike) == (
        52.0, 81.0, 1.7)
    assert (e.fp32_mult, e.fp32_add, e.fp32_mac) == (3.7, 0.9, 4.6)


def test_run_reports_energy_consistently():
    res = ne.run("linear", overrides={"simulation.duration": 1.0,
                                      "energy.radio_J_per_bit": 2e-6})
    s, ds = res.summary, res.dataset
    spikes = int(ds.spikes.values.sum())
    assert s["spikes"] == spikes > 0
    assert s["energy_pJ"] == pytest.approx(23.6 * spikes, rel=1e-12)
    np.testing.assert_allclose(ds.energy_per_step_pJ.values,
                               23.6 * ds.spikes.values.sum(axis=1), rtol=1e-12)
    assert float(ds.energy_cumulative_pJ.values[-1]) == pytest.approx(s["energy_pJ"])
    assert np.all(np.diff(ds.energy_cumulative_pJ.values) >= 0)
    nbytes = s["bytes_up"] + s["bytes_down"]
    assert s["energy_radio_J"] == pytest.approx(nbytes * 8 * 2e-6, rel=1e-12)
    assert s["radio_over_spike_energy"] == pytest.approx(
        s["energy_radio_pJ"] / s["energy_pJ"], rel=1e-12)
    assert s["radio_over_spike_energy"] > 1  # one message costs more than all the spikes
    # the Loihi synaptic-update count is the learning sub-steps times N x Nb synapses
    assert s["loihi_synaptic_updates"] == s["weight_updates"] * s["N"] * s["n_basis"]
