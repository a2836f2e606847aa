"""Errors raised by graindrag."""

from __future__ import annotations


class ConfigError(ValueError):
    """A configuration value is invalid; names the field and the value."""

    def __init__(self, field: str, value, reason: str):
        self.field = field
        self.value = value
        super().__init__(f"{field} = {value!r}: {reason}")


class SimulationBlowUp(RuntimeError):
    """The run became unphysical (non-finite values or a runaway overlap)."""

    def __init__(self, step: int, particle: int, reason: str):
        self.step = step
        self.particle = particle
        super().__init__(f"simulation blew up at step {step}, particle id {particle}: {reason}")


class CapacityError(RuntimeError):
    """A fixed-capacity buffer is too small."""


class CorruptFile(ValueError):
    """A file graindrag wrote (cached bed, checkpoint) is damaged: names it and why."""

    def __init__(self, path, reason: str):
        self.path = path
        super().__init__(f"{path}: {reason}")
