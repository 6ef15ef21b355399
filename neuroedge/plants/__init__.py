"""Plants: what the edge network drives (seed eq. 11, 16)."""

from neuroedge.plants.base import Plant
from neuroedge.plants.gym import GymPlant
from neuroedge.plants.lti import LTIPlant, zoh

__all__ = ["GymPlant", "Plant", "LTIPlant", "zoh"]
