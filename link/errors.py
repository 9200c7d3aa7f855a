"""The link package's exceptions: our own mistakes apart from the peer's (h11's split)."""

from __future__ import annotations


class LinkError(Exception):
    """Base of every error raised by ``link``."""


class LocalProtocolError(LinkError):
    """We were asked to do something the protocol does not allow (a bug on our side)."""


class RemoteProtocolError(LinkError):
    """The peer sent something the protocol does not allow."""


class TransportError(LinkError, OSError):
    """A transport URL is malformed or its endpoint cannot be opened."""


class SigningError(LinkError, ValueError):
    """A MAVLink 2 signing key or key file is unusable (wrong length, not hex, too open a file mode)."""
