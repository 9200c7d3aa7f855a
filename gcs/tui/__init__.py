"""Textual ground station: ``GcsApp`` (the shell), the flight screen, the simulated-vehicle launcher."""

from __future__ import annotations

from gcs.tui.app import GcsApp

__all__ = ["GcsApp"]
