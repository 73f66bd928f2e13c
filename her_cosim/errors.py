"""Exceptions raised by her_cosim."""

from __future__ import annotations


class HerError(Exception):
    """Base class of every error raised by her_cosim."""


class FMUBuildError(HerError):
    """The FMU could not be built (cmake failed).

    Parameters
    ----------
    message : str
        What failed.
    output : str
        The tail of cmake's output, appended to the message and kept in :attr:`output`.
    """

    def __init__(self, message: str, output: str = "") -> None:
        super().__init__(message + (f"\n--- cmake output (tail) ---\n{output}" if output else ""))
        self.output = output


class FMUError(HerError):
    """An FMI call returned fmi2Error/fmi2Fatal (or an argument was refused before the call).

    Attributes
    ----------
    function : str
        The FMI function (or Plant method) that failed.
    status : int | None
        The FMI status returned, when there was a call.
    log : list[str]
        The last messages the FMU logged before the failure.
    """

    def __init__(self, message: str, function: str = "", status: int | None = None,
                 log: list[str] | None = None) -> None:
        super().__init__(message)
        self.function = function
        self.status = status
        self.log = list(log or [])


class ParameterError(HerError, ValueError):
    """An unknown parameter name, or a value of the wrong type, given to the Plant."""


class ScenarioError(HerError, ValueError):
    """A scenario that cannot be run: unknown id, malformed TOML, bad field or value."""
