"""The errors the library raises. Every one carries a message meant for a user: it names the
field or file, the value and what is allowed (or what happened, and where).

``ParameterError`` and its subclasses are bad input (the CLI exits 2 and writes nothing);
``SimulationError`` is a run that produced no true result (a NaN, a diverged integration), which
the CLI reports with exit code 1 and never as numbers; ``OutputError`` an output that could not be
written (a full disk, a folder in the way), also exit code 1, with nothing half-written.
"""

from __future__ import annotations

__all__ = ["SuspensionError", "ParameterError", "ParameterTypeError", "ParameterKeyError", "ControllerOutputError",
           "DesignError", "DesignFileError", "NotCertifiedError",
           "SimulationError", "DivergedError", "MissingDependencyError", "OutputError"]


class SuspensionError(Exception):
    """Base class of every error this package raises on purpose."""


class ParameterError(SuspensionError, ValueError):
    """A parameter value, key or file was refused; the message names the field."""


class ParameterTypeError(ParameterError, TypeError):
    """An argument of the wrong kind (a Config where a VehicleParams is expected, a string where a
    number is); also a ``TypeError``, so ``except TypeError`` still catches it."""


class ParameterKeyError(ParameterError, KeyError):
    """A name that is not there (a signal a run did not record); also a ``KeyError``, so a mapping's
    ``except KeyError`` still catches it. Its text is the message itself (a KeyError's is quoted)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class ControllerOutputError(ParameterError):
    """A user-supplied outer controller returned forces of the wrong shape or type, or a force that
    is not finite; the message names the controller, what it returned and what is allowed."""


class DesignError(ParameterError):
    """The LMIs could not be solved or a design is unusable; the message says why."""


class DesignFileError(DesignError):
    """A design file is unreadable, malformed, or does not match the vehicle it is used with."""


class NotCertifiedError(DesignError):
    """A design failed its independent certificate; it is never used by a controller."""


class SimulationError(SuspensionError):
    """A simulation that produced no true result."""


class DivergedError(SimulationError):
    """A scenario's state became non-finite or exploded.

    Attributes: ``scenario`` (index in the batch), ``label``, ``time_s`` (first bad sample) and
    ``reason``.
    """

    def __init__(self, scenario: int, time_s: float, reason: str, label: str | None = None) -> None:
        self.scenario, self.time_s, self.reason, self.label = scenario, time_s, reason, label
        who = f"scenario {scenario}" + (f" ({label})" if label else "")
        super().__init__(f"{who} diverged at t = {time_s:.4g} s: {reason}")


class MissingDependencyError(SuspensionError, ImportError):
    """An optional dependency needed for this call is not installed; the message names it."""


class OutputError(SuspensionError):
    """An output that could not be written (a full disk, a folder in the way, an I/O error); the
    message names the file, and nothing of the output set was committed."""
