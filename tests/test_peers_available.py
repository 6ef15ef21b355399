"""``neuroedge.peers.available`` follows whether nengo imports (runs with or without it)."""

import builtins

import pytest

from neuroedge import NeuroedgeError
from neuroedge.peers import available, run_pes


def test_without_nengo_available_is_false_and_run_says_how_to_install(monkeypatch):
    real = builtins.__import__

    def no_nengo(name, *args, **kwargs):
        if name == "nengo" or name.startswith("nengo."):
            raise ImportError("No module named 'nengo'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_nengo)
    assert available() is False
    with pytest.raises(NeuroedgeError, match="pip install"):
        run_pes("linear")


def test_available_is_true_exactly_when_nengo_imports():
    try:
        import nengo  # noqa: F401
        expected = True
    except ImportError:
        expected = False
    assert available() is expected
