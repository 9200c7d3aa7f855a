"""Errors of the offline analysis. Each is bad input that ``gcs analyse`` reports in one line (exit 2)."""

from __future__ import annotations


class AnalysisError(ValueError):
    """Base: a log or an option the analysis cannot work with."""


class NoPositionError(AnalysisError):
    """The log has no LOCAL_POSITION_NED sample, so there is no vehicle time base and nothing to score."""


class WindowError(AnalysisError):
    """A ``--window`` that is malformed or lies outside the flight."""


class ObjectiveError(AnalysisError):
    """A malformed ``--objective``."""
