"""Errors that name what is wrong. The CLI turns each into a one-line message and exit code 2."""


class NeuroedgeError(ValueError):
    """A bad input: a malformed scenario, a wrong matrix shape, a NaN state, an unknown option."""
