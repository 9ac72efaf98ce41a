"""Errors the simulator raises for bad input: each message is one line naming the fault."""
from sim.spaces import InvalidInput


class ConfigError(ValueError):
    """A bad environment name, field or value."""


__all__ = ["ConfigError", "InvalidInput"]
