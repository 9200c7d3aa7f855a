"""The MAVLink dialect we speak: pymavlink's generated ``common`` module, MAVLink 2.

Everything outside ``link/`` takes message classes and constants from here (``from link.dialect import
mav``), never from pymavlink, so there is one place that chooses the dialect. Importing the generated
v20 module directly needs no ``MAVLINK20`` environment variable (that is a ``mavutil`` switch).

pymavlink 2.4.50's ``common`` lacks the component information messages that PX4 v1.18 speaks (common.xml has
had them since 2022): COMPONENT_INFORMATION (395) and COMPONENT_METADATA (397). They are added here, as
pymavlink's ``mavgen`` (Python3, wire protocol 2.0) generates them from common.xml's definitions (CRC_EXTRA 0
and 182, as PX4's generated C headers say; tests/link/test_dialect_extra.py recomputes them with
``pymavlink.generator.mavparse``), when the installed pymavlink does not have them itself.
"""

from __future__ import annotations

import struct

from pymavlink.dialects.v20 import common as mav

MAVLinkMessage = mav.MAVLink_message


class _ComponentInformation(mav.MAVLink_message):  # type: ignore[misc]
    """COMPONENT_INFORMATION (deprecated since 2022-04 for COMPONENT_METADATA): general metadata URI and CRC."""

    id = 395
    msgname = "COMPONENT_INFORMATION"
    fieldnames = ["time_boot_ms", "general_metadata_file_crc", "general_metadata_uri",
                  "peripherals_metadata_file_crc", "peripherals_metadata_uri"]
    ordered_fieldnames = ["time_boot_ms", "general_metadata_file_crc", "peripherals_metadata_file_crc",
                          "general_metadata_uri", "peripherals_metadata_uri"]
    fieldtypes = ["uint32_t", "uint32_t", "char", "uint32_t", "char"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {"time_boot_ms": "ms"}
    native_format = bytearray(b"<IIIcc")
    orders = [0, 1, 3, 2, 4]
    lengths = [1, 1, 1, 1, 1]
    array_lengths = [0, 0, 0, 100, 100]
    crc_extra = 0
    unpacker = struct.Struct("<III100s100s")
    instance_field = None
    instance_offset = -1

    def __init__(self, time_boot_ms: int, general_metadata_file_crc: int, general_metadata_uri: bytes,
                 peripherals_metadata_file_crc: int, peripherals_metadata_uri: bytes) -> None:
        mav.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.time_boot_ms = time_boot_ms
        self.general_metadata_file_crc = general_metadata_file_crc
        self._general_metadata_uri_raw = general_metadata_uri
        self.general_metadata_uri = general_metadata_uri.split(b"\x00", 1)[0].decode("ascii", errors="replace")
        self.peripherals_metadata_file_crc = peripherals_metadata_file_crc
        self._peripherals_metadata_uri_raw = peripherals_metadata_uri
        self.peripherals_metadata_uri = peripherals_metadata_uri.split(b"\x00", 1)[0].decode("ascii",
                                                                                              errors="replace")

    def pack(self, mav_: object, force_mavlink1: bool = False) -> bytes:
        return bytes(self._pack(mav_, self.crc_extra, self.unpacker.pack(
            self.time_boot_ms, self.general_metadata_file_crc, self.peripherals_metadata_file_crc,
            self._general_metadata_uri_raw, self._peripherals_metadata_uri_raw), force_mavlink1=force_mavlink1))


class _ComponentMetadata(mav.MAVLink_message):  # type: ignore[misc]
    """COMPONENT_METADATA: the MAVLink FTP URI and CRC of the component's general metadata file."""

    id = 397
    msgname = "COMPONENT_METADATA"
    fieldnames = ["time_boot_ms", "file_crc", "uri"]
    ordered_fieldnames = ["time_boot_ms", "file_crc", "uri"]
    fieldtypes = ["uint32_t", "uint32_t", "char"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {"time_boot_ms": "ms"}
    native_format = bytearray(b"<IIc")
    orders = [0, 1, 2]
    lengths = [1, 1, 1]
    array_lengths = [0, 0, 100]
    crc_extra = 182
    unpacker = struct.Struct("<II100s")
    instance_field = None
    instance_offset = -1

    def __init__(self, time_boot_ms: int, file_crc: int, uri: bytes) -> None:
        mav.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.time_boot_ms = time_boot_ms
        self.file_crc = file_crc
        self._uri_raw = uri
        self.uri = uri.split(b"\x00", 1)[0].decode("ascii", errors="replace")

    def pack(self, mav_: object, force_mavlink1: bool = False) -> bytes:
        return bytes(self._pack(mav_, self.crc_extra, self.unpacker.pack(self.time_boot_ms, self.file_crc,
                                                                         self._uri_raw),
                                force_mavlink1=force_mavlink1))


for _cls, _attr in ((_ComponentInformation, "MAVLink_component_information_message"),
                    (_ComponentMetadata, "MAVLink_component_metadata_message")):
    if _cls.id not in mav.mavlink_map:
        setattr(mav, _attr, _cls)
        setattr(mav, f"MAVLINK_MSG_ID_{_cls.msgname}", _cls.id)
        mav.mavlink_map[_cls.id] = _cls

__all__ = ["MAVLinkMessage", "mav"]
