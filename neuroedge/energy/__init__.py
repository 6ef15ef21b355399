"""Energy models: the seed's 23.6 pJ per spike, Loihi's op-level figures, a conventional
fp32 baseline for the same network, and the radio energy of the link's bytes."""

from neuroedge.energy.models import EnergyModel, energy_report

__all__ = ["EnergyModel", "energy_report"]
