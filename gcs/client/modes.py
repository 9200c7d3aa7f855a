"""PX4 flight-mode names from HEARTBEAT ``custom_mode`` (main mode bits 16–23, sub mode 24–31).

The tables live in ``link.profile`` (one home for what vehicle, bridge and ground station agree on); this
module keeps the names the client has always exported.
"""

from __future__ import annotations

from link.heartbeat import px4_custom_mode
from link.profile import AUTO_SUB_MODES, MAIN_MODES, px4_mode_from_name, px4_mode_name

__all__ = ["AUTO_SUB_MODES", "MAIN_MODES", "px4_custom_mode", "px4_mode_from_name", "px4_mode_name"]
