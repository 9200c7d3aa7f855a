"""The controllers package's exceptions."""

from __future__ import annotations


class ControllerError(Exception):
    """Base of every error raised by ``controllers``."""


class ControllerParamError(ControllerError, ValueError):
    """A parameter is outside its allowed range; the message names it and the range."""
