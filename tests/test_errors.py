"""The exception hierarchy: one base a caller catches for every bad input, subclasses by kind."""

import numpy as np
import pytest

import neuroedge as ne
from neuroedge import errors
from neuroedge.cli.main import main


def test_every_kind_is_a_neuroedge_error_and_a_value_error():
    for cls in (errors.ScenarioError, errors.BuildError, errors.LinkError,
                errors.SimulationError):
        assert issubclass(cls, errors.NeuroedgeError) and issubclass(cls, ValueError)
    assert ne.NeuroedgeError is errors.NeuroedgeError


@pytest.mark.parametrize("overrides", [{"network.nope": 1}, {"network.N": -1},
                                       {"network.N": "many"}])
def test_a_bad_scenario_is_a_scenario_error(overrides):
    with pytest.raises(errors.ScenarioError):
        ne.load_scenario("linear", overrides=overrides)


def test_an_unknown_scenario_is_a_scenario_error():
    with pytest.raises(errors.ScenarioError, match="no-such-scenario"):
        ne.load_scenario("no-such-scenario")


def test_a_plant_that_does_not_fit_is_a_build_error():
    class Half:  # no step, no dt
        state = np.zeros(2)

    with pytest.raises(errors.BuildError, match="has no"):
        ne.run("linear", plant=Half())


def test_the_cli_still_says_one_line_and_exits_2(capsys):
    assert main(["run", "linear", "--set", "network.nope=1", "--no-figures"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("neuroedge: error:") and "\n" not in err
