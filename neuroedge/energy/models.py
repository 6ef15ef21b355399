"""Energy estimates of one run.

* Seed: 23.6 pJ per spike (seed section 4.1, citing Davies et al. 2018).
* Loihi op level (Davies et al. 2018, Table 2): synaptic spike op 23.6 pJ, synaptic update
  120 pJ, neuron update 52 pJ (inactive) / 81 pJ (active, i.e. it spiked), within-tile spike
  1.7 pJ. Op counts of our network: each spike is delivered over N fast synapses (and Nb basis
  synapses in rate mode); the graded slow input ``Omega_s psi`` costs N x Nb synaptic ops
  whenever ``psi`` changes (every sub-step in rate mode, every control step in state mode);
  each learning sub-step updates N x Nb synapses; every neuron is updated every sub-step.
* Conventional (Horowitz 2014, 45 nm, fp32): the same network computed densely every sub-step,
  at 4.6 pJ per multiply-accumulate; a tanh is counted as 10 MACs.
* Radio: the bytes that crossed the link times 8 times ``radio_J_per_bit`` (a documented
  parameter: tens of nJ/bit for a low-power short-range radio, a few uJ/bit for a spacecraft
  S-band transmitter of a few watts at 1-2 Mbit/s).
"""

from __future__ import annotations

from dataclasses import asdict

from neuroedge._checks import Number, param, spec


@spec("energy")
class EnergyModel:
    """Energy figures (pJ unless said), the scenario's ``[energy]`` table."""

    pJ_per_spike: Number = param(23.6, "Energy of one spike (seed section 4.1).", gt=0)
    loihi_syn_spike_op: Number = param(23.6, "Loihi synaptic spike op.", gt=0)
    loihi_syn_update: Number = param(120.0, "Loihi synaptic update.", gt=0)
    loihi_neuron_inactive: Number = param(52.0, "Loihi neuron update, inactive.", gt=0)
    loihi_neuron_active: Number = param(81.0, "Loihi neuron update, active (it spiked).",
                                        gt=0)
    loihi_tile_spike: Number = param(1.7, "Loihi within-tile spike.", gt=0)
    fp32_mult: Number = param(3.7, "fp32 multiply (Horowitz 2014, 45 nm).", gt=0)
    fp32_add: Number = param(0.9, "fp32 add (Horowitz 2014, 45 nm).", gt=0)
    fp32_mac: Number = param(4.6, "fp32 multiply-accumulate.", gt=0)
    tanh_macs: Number = param(10.0, "A tanh counted as this many MACs.", gt=0)
    radio_J_per_bit: Number = param(5e-8, "Radio energy per bit (J/bit).", gt=0)

    def as_dict(self) -> dict:
        """The figures as a plain dictionary.

        Returns
        -------
        dict
        """
        return asdict(self)


def energy_report(
    model: EnergyModel, *, spikes: int, N: int, Nb: int, m: int, nx: int, steps: int,
    substeps: int, learn_substeps: int, basis_input: str, bytes_total: int,
) -> dict:
    """All energy estimates of one run, in pJ (radio also in J).

    Parameters
    ----------
    model : EnergyModel
    spikes : int
        Spikes emitted.
    N, Nb : int
        Neurons and basis functions.
    m, nx : int
        Input and state (observation) dimensions.
    steps, substeps : int
        Control steps and network sub-steps per control step.
    learn_substeps : int
        Sub-steps at which the slow weights were updated.
    basis_input : {"rate", "state"}
    bytes_total : int
        Bytes that crossed the link, both ways.

    Returns
    -------
    dict
        Every estimate (``energy_pJ``, ``energy_loihi_ops_pJ``, ``energy_conventional_pJ``,
        ``energy_radio_pJ``, ...) and the op counts behind them.
    """
    sub = steps * substeps
    rate = basis_input == "rate"
    # Loihi op counts
    syn_ops = spikes * (N + (Nb if rate else 0)) + N * Nb * (sub if rate else steps)
    syn_updates = learn_substeps * N * Nb
    loihi = (
        syn_ops * model.loihi_syn_spike_op
        + syn_updates * model.loihi_syn_update
        + spikes * model.loihi_neuron_active
        + (N * sub - spikes) * model.loihi_neuron_inactive
        + spikes * model.loihi_tile_spike
    )
    # conventional dense fp32 per sub-step
    macs_sub = m * N + N * m + N * N + N + N * Nb  # readout, D^T e, recurrence, leak, slow input
    if rate:
        macs_sub += N * Nb + Nb * model.tanh_macs  # basis M^T r and tanh
    macs = macs_sub * sub + learn_substeps * N * Nb
    if not rate:
        macs += steps * (nx * Nb + Nb * model.tanh_macs)
    conventional = macs * model.fp32_mac
    radio_J = bytes_total * 8 * model.radio_J_per_bit
    return {
        "energy_pJ": spikes * model.pJ_per_spike,
        "energy_loihi_ops_pJ": loihi,
        "loihi_synaptic_ops": syn_ops,
        "loihi_synaptic_updates": syn_updates,
        "energy_conventional_pJ": conventional,
        "conventional_macs": macs,
        "spike_energy_over_conventional": spikes * model.pJ_per_spike / conventional,
        "energy_radio_pJ": radio_J * 1e12,
        "energy_radio_J": radio_J,
        "radio_J_per_bit": model.radio_J_per_bit,
    }
