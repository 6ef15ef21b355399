"""Errors that name what is wrong. The CLI turns each into a one-line message and exit code 2.

Every error neuroedge raises on purpose is a :class:`NeuroedgeError`; catch it to catch them
all, or one of its subclasses for one kind of failure::

    import neuroedge as ne
    from neuroedge.errors import ScenarioError

    try:
        ne.run("linear", overrides={"network.N": -1})
    except ScenarioError as exc:
        print(exc)        # one line naming the key and what is wrong with it

:class:`NeuroedgeError` is a :class:`ValueError`, so code that catches ``ValueError`` keeps
working. Some checks raise the base class itself rather than a subclass: catch
:class:`NeuroedgeError` to be sure to catch every bad input.
"""

__all__ = ["BuildError", "LinkError", "NeuroedgeError", "ScenarioError", "SimulationError"]


class NeuroedgeError(ValueError):
    """A bad input: a malformed scenario, a wrong matrix shape, a NaN state, an unknown option."""


class ScenarioError(NeuroedgeError):
    """A scenario that cannot be loaded: an unknown name or key, a value of the wrong type or
    out of its bounds, an inconsistent combination of keys."""


class BuildError(NeuroedgeError):
    """A scenario that loads but cannot be assembled into a system: a plant or controller of
    the wrong shape, a cloud model at another control step, an unstable sampled loop."""


class LinkError(NeuroedgeError):
    """The link between cloud and edge cannot be set up or fails while running: a transport
    that is not installed, an endpoint that cannot be opened, a peer that does not answer."""


class SimulationError(NeuroedgeError):
    """A run that cannot go on: a state or input that is not finite where it must be, a run too
    large for the memory, arguments of the wrong kind for a run."""
