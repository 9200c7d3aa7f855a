"""The MAVLink dialect we speak: pymavlink's generated ``common`` module, MAVLink 2.

Everything outside ``link/`` takes message classes and constants from here (``from link.dialect import
mav``), never from pymavlink, so there is one place that chooses the dialect. Importing the generated
v20 module directly needs no ``MAVLINK20`` environment variable (that is a ``mavutil`` switch).
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav

MAVLinkMessage = mav.MAVLink_message

__all__ = ["MAVLinkMessage", "mav"]
