"""The scenario and its specs: TOML files validated when they load, every error naming the field."""

from neuroedge.config.scenario import (
    Scenario,
    apply_overrides,
    builtin_names,
    from_dict,
    load_scenario,
    parse_set,
    parse_value,
)
from neuroedge.config.specs import TeachingParams

__all__ = ["Scenario", "TeachingParams", "apply_overrides", "builtin_names", "from_dict",
           "load_scenario", "parse_set", "parse_value"]
