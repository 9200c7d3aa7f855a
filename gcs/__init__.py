"""Ground station: async client (``gcs.client``), MCAP recorder, analysis, Textual TUI."""

from gcs.client import GcsError, Vehicle

__all__ = ["GcsError", "Vehicle"]
