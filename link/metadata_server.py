"""A component's parameter metadata, served the way PX4 serves it (sans-IO): COMPONENT_METADATA on request, the files
over MAVLink FTP.

``MetadataServer(specs)`` turns a parameter table (``link.params.ParamSpec``: description, unit, range, default,
enumeration, group) into PX4's two files (``link.component_metadata``): ``etc/extras/parameters.json.xz`` and
``etc/extras/component_general.json.xz``, whose type-1 entry names the first by ``mftp://`` URI and CRC. A
MAV_CMD_REQUEST_MESSAGE for COMPONENT_METADATA (397) or the older COMPONENT_INFORMATION (395) is answered with
``mftp://etc/extras/component_general.json.xz`` and the general file's CRC (over its uncompressed JSON, as PX4).
``files`` is what a ``link.ftp.FtpResponder`` serves: the two ``.xz`` files only, as PX4 (2.3 kB for the
vehicle's 69 parameters; their uncompressed JSON, 20 kB, would let two small frames draw ten times more: it is in
``json`` for tests and tools, not served). The files are built once, from the specs as given: the defaults are the
table's defaults.
"""

from __future__ import annotations

from collections.abc import Sequence

from link.component_metadata import (
    GENERAL_PATH,
    MFTP,
    PARAMETER_PATH,
    TYPE_NAMES,
    TYPE_PARAMETER,
    MetadataType,
    ParamMeta,
    compress,
    crc32,
    general_json,
    parameters_json,
)
from link.dialect import MAVLinkMessage, mav
from link.params import ParamSpec

#: the message ids a REQUEST_MESSAGE may ask for
METADATA_MESSAGE_IDS = (mav.MAVLINK_MSG_ID_COMPONENT_METADATA, mav.MAVLINK_MSG_ID_COMPONENT_INFORMATION)


def spec_meta(spec: ParamSpec) -> ParamMeta:
    """A parameter's spec as its metadata entry."""
    return ParamMeta(name=spec.name, type=TYPE_NAMES[spec.type], short_desc=spec.description,
                     long_desc=spec.long_desc, units=spec.units, default=spec.default,
                     min=spec.min if spec.min > float("-inf") else None,
                     max=spec.max if spec.max < float("inf") else None,
                     values=tuple((float(v), d) for v, d in spec.values), group=spec.group)


class MetadataServer:
    """The files and the REQUEST_MESSAGE answers of one component's parameter metadata (module docstring)."""

    def __init__(self, specs: Sequence[ParamSpec]) -> None:
        params_json = parameters_json(spec_meta(s) for s in specs)
        params_xz = compress(params_json)
        self.parameters_crc = crc32(params_xz)  # PX4: the fileCrc of a type is the CRC of the file served
        general = general_json([MetadataType(TYPE_PARAMETER, MFTP + PARAMETER_PATH, self.parameters_crc)])
        self.general_crc = crc32(general)  # PX4: the general file's CRC is over its uncompressed JSON
        self.files: dict[str, bytes] = {PARAMETER_PATH: params_xz, GENERAL_PATH: compress(general)}
        self.json: dict[str, bytes] = {PARAMETER_PATH: params_json, GENERAL_PATH: general}

    @property
    def uri(self) -> str:
        return MFTP + GENERAL_PATH

    def answer(self, msg_id: int, time_boot_ms: int) -> list[MAVLinkMessage] | None:
        """The message a REQUEST_MESSAGE for ``msg_id`` asks for, or None if it is not ours to answer."""
        uri = self.uri.encode()
        if msg_id == mav.MAVLINK_MSG_ID_COMPONENT_METADATA:
            return [mav.MAVLink_component_metadata_message(time_boot_ms & 0xFFFFFFFF, self.general_crc, uri)]
        if msg_id == mav.MAVLINK_MSG_ID_COMPONENT_INFORMATION:
            return [mav.MAVLink_component_information_message(time_boot_ms & 0xFFFFFFFF, self.general_crc, uri,
                                                              0, b"")]
        return None
