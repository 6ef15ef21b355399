"""Experiments: scenarios (TOML), the closed loop, metrics and labelled results."""

from neuroedge.experiments.run import RunResult, run
from neuroedge.experiments.scenario import Scenario, builtin_names, load_scenario

__all__ = ["RunResult", "Scenario", "builtin_names", "load_scenario", "run"]
