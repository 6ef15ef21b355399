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
* A conventional edge (no network: the cloud sends its policy's parameters once and the edge
  computes the policy in fp32): :class:`OpCount` per control step, :func:`lqr_ops` for
  ``u = -K x``, :func:`cbf_sphere_ops` for the one-sphere CBF filter in closed form, priced
  with the same Horowitz figures by :func:`conventional_edge_energy`. Horowitz gives no figure
  for a division or a square root: each is counted as :data:`DIV_MULTS` (resp.
  :data:`SQRT_MULTS`) fp32 multiplies (a Newton-Raphson reciprocal or square root from a table
  seed takes two iterations of a few multiply-adds); a compare is counted as an fp32 add.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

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


#: a division counted as this many fp32 multiplies (Horowitz 2014 gives no figure)
DIV_MULTS = 5
#: a square root counted as this many fp32 multiplies (Horowitz 2014 gives no figure)
SQRT_MULTS = 5


@dataclass(frozen=True)
class OpCount:
    """fp32 operations of one control step of a conventional edge.

    Parameters
    ----------
    mac, mult, add, div, sqrt, compare : int
        Multiply-accumulates, multiplies, adds (subtractions), divisions, square roots and
        compares.
    """

    mac: int = 0
    mult: int = 0
    add: int = 0
    div: int = 0
    sqrt: int = 0
    compare: int = 0

    def __add__(self, other: OpCount) -> OpCount:
        return OpCount(**{f.name: getattr(self, f.name) + getattr(other, f.name)
                          for f in fields(self)})

    def energy_pJ(self, model: EnergyModel) -> float:
        """The energy of these operations (pJ): MACs at ``fp32_mac``, multiplies at
        ``fp32_mult``, adds and compares at ``fp32_add``, a division (square root) at
        :data:`DIV_MULTS` (:data:`SQRT_MULTS`) multiplies.

        Parameters
        ----------
        model : EnergyModel

        Returns
        -------
        float
        """
        mults = self.mult + DIV_MULTS * self.div + SQRT_MULTS * self.sqrt
        return (self.mac * model.fp32_mac + mults * model.fp32_mult
                + (self.add + self.compare) * model.fp32_add)

    def as_dict(self) -> dict:
        """The counts as a plain dictionary.

        Returns
        -------
        dict
        """
        return asdict(self)


def lqr_ops(m: int, nx: int) -> OpCount:
    """One step of ``u = -K x`` (the sign folded into the stored gain): ``m nx`` MACs.

    Parameters
    ----------
    m, nx : int
        Inputs and states.

    Returns
    -------
    OpCount
    """
    return OpCount(mac=m * nx)


def cbf_sphere_ops(m: int, nx: int, moving: bool) -> OpCount:
    """One step of the one-sphere CBF filter in closed form, without a box (the arithmetic of
    :func:`neuroedge.control.cbf._filter_one`), with the model rows ``A_p``, ``A_p A`` and
    ``A_p B`` counted dense, constants (``R^2``, ``alpha1 + alpha2``, ``alpha1 alpha2``)
    computed once at configuration.

    Parameters
    ----------
    m, nx : int
        Inputs and states.
    moving : bool
        The sphere moves (its centre ``c0 + v t`` and ``w = A_p x - v`` cost 3 MACs and 3 adds).

    Returns
    -------
    OpCount
        ``u_nom = -K x`` (``m nx`` MAC); ``A_p x`` and ``A_p A x`` (``6 nx`` MAC); the centre
        (3 MAC if moving); ``d = p - c`` (3 add) and ``w`` (3 add if moving); ``d.d``, ``d.w``,
        ``w.w``, ``d.(A_p A x)`` (12 MAC); ``g = 2 (A_p B)^T d`` (``3 m`` MAC, ``m`` mult);
        ``h = d.d - R^2`` (1 add), ``h_dot = 2 d.w`` (1 mult); ``f = 2 (w.w + d.A_pA x) +
        (a1 + a2) h_dot + a1 a2 h`` (1 add, 1 mult, 2 MAC); ``|g|`` (``m`` MAC, 1 sqrt, 1 compare
        against zero); ``1 / |g|`` (1 div), ``g / |g|`` (``m`` mult), ``lo = -f / |g|``
        (1 mult); ``g.u_nom`` (``m`` MAC), ``lo - g.u_nom`` (1 add) and its compare with 0;
        ``u = u_nom + lambda g`` (``m`` MAC).
    """
    mv = 1 if moving else 0
    return OpCount(mac=m * nx + 6 * nx + 3 * mv + 12 + 3 * m + 2 + m + m + m,
                   mult=m + 1 + 1 + m + 1, add=3 + 3 * mv + 1 + 1 + 1, div=1, sqrt=1,
                   compare=2)


def conventional_edge_energy(model: EnergyModel, ops: OpCount, steps: int,
                             bytes_total: int) -> dict:
    """Energy of a conventional edge: ``ops`` every control step, and the radio of its bytes.

    Parameters
    ----------
    model : EnergyModel
    ops : OpCount
        Operations of one control step.
    steps : int
        Control steps computed on the edge.
    bytes_total : int
        Bytes that crossed the link, both ways.

    Returns
    -------
    dict
        ``energy_per_step_pJ``, ``energy_compute_pJ``, ``energy_radio_pJ``, ``energy_radio_J``,
        ``ops_per_step``.
    """
    per_step = ops.energy_pJ(model)
    radio_J = bytes_total * 8 * model.radio_J_per_bit
    return {"energy_per_step_pJ": per_step, "energy_compute_pJ": per_step * steps,
            "energy_radio_pJ": radio_J * 1e12, "energy_radio_J": radio_J,
            "ops_per_step": ops.as_dict()}
