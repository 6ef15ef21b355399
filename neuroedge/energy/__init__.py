"""Energy models: the seed's 23.6 pJ per spike, Loihi's op-level figures, a conventional
fp32 baseline for the same network, and the radio energy of the link's bytes."""

from neuroedge.energy.models import (
    EnergyModel,
    OpCount,
    cbf_sphere_ops,
    conventional_edge_energy,
    energy_report,
    lqr_ops,
)

__all__ = ["EnergyModel", "OpCount", "cbf_sphere_ops", "conventional_edge_energy",
           "energy_report", "lqr_ops"]
