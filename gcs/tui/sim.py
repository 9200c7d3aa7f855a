"""``gcs tui --sim``: the vehicle process (:class:`gcs.sim_process.SimVehicle`) and where its log goes."""

from __future__ import annotations

import tempfile
from pathlib import Path

from gcs.sim_process import SimVehicle, free_udp_port

__all__ = ["SimVehicle", "free_udp_port", "sim_log_path"]


def sim_log_path(record: Path | None) -> Path:
    """Where the vehicle's output goes: beside the recording, else in a new temporary directory."""
    if record is not None:
        return record.with_name(record.stem + "-sim-vehicle.log")
    return Path(tempfile.mkdtemp(prefix="gcs-sim-")) / "sim-vehicle.log"
