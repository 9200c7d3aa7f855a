"""Typed errors of the ground-station client; every one is a ``GcsError``."""

from __future__ import annotations


class GcsError(Exception):
    """Base of every error raised by ``gcs.client``."""


class ConnectTimeout(GcsError, TimeoutError):
    """No autopilot HEARTBEAT arrived within ``Vehicle.connect``'s ``timeout_s``."""


class CommandError(GcsError):
    """A command did not succeed. ``command`` is the MAV_CMD id, ``result`` the MAV_RESULT (or None)."""

    def __init__(self, message: str, *, command: int, result: int | None = None) -> None:
        super().__init__(message)
        self.command = command
        self.result = result


class CommandDenied(CommandError):
    """COMMAND_ACK DENIED or TEMPORARILY_REJECTED: the vehicle refused in its current state."""


class CommandFailed(CommandError):
    """COMMAND_ACK FAILED (or another non-accepting result such as CANCELLED)."""


class CommandTimeout(CommandError, TimeoutError):
    """No COMMAND_ACK after every retry."""


class CommandUnsupported(CommandError):
    """COMMAND_ACK UNSUPPORTED, or the vehicle lacks what the command needs (no WIND_COV for a gust)."""


class ParamError(GcsError):
    """A parameter does not exist, a value was refused, or the vehicle did not answer."""


class ParamNotFound(ParamError):
    """The vehicle said the parameter does not exist (PARAM_ERROR MAV_PARAM_ERROR_DOES_NOT_EXIST): it is not
    this vehicle's (PX4 has no ``CTL_LAW``), as opposed to a read that went unanswered."""


class MissionError(GcsError):
    """A mission upload, download or clear was refused or timed out."""
