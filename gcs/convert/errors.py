"""Errors of ``gcs convert``: each one is reported as one line on stderr with exit status 2."""

from __future__ import annotations


class ConvertError(ValueError):
    """Base of the converter's errors: the input or output cannot be used."""


class NotATlogError(ConvertError):
    """The input holds no MAVLink frame in tlog records (8-byte timestamp + frame)."""


class NotAnMcapError(ConvertError):
    """The input does not start with the MCAP magic, or has no readable record."""


class NoRawFramesError(ConvertError):
    """The MCAP file has no ``/mavlink/raw`` frames to export."""


class BadRawFrameError(ConvertError):
    """A ``/mavlink/raw`` message that is not our raw-frame JSON (``dir``, ``b64``)."""


class NotAUlogError(ConvertError):
    """The input is not a PX4 ULog (no ULog magic, too short, or pyulog cannot parse it)."""


class NoUlogDataError(ConvertError):
    """The ULog holds no sample of any topic the converter maps (nothing to write)."""
