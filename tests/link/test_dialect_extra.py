"""COMPONENT_INFORMATION (395) and COMPONENT_METADATA (397), which link.dialect adds to pymavlink's common: their
CRC_EXTRA and wire layout recomputed by pymavlink's own generator from common.xml's definitions, and a round trip
through our codec."""

from __future__ import annotations

from pathlib import Path

import pytest
from pymavlink.generator import mavparse

from link.codec import Codec
from link.dialect import mav

XML = """<?xml version="1.0"?>
<mavlink><version>3</version><dialect>0</dialect><messages>
  <message id="395" name="COMPONENT_INFORMATION"><description>d</description>
    <field type="uint32_t" name="time_boot_ms" units="ms">t</field>
    <field type="uint32_t" name="general_metadata_file_crc">c</field>
    <field type="char[100]" name="general_metadata_uri">u</field>
    <field type="uint32_t" name="peripherals_metadata_file_crc">c</field>
    <field type="char[100]" name="peripherals_metadata_uri">u</field>
  </message>
  <message id="397" name="COMPONENT_METADATA"><description>d</description>
    <field type="uint32_t" name="time_boot_ms" units="ms">t</field>
    <field type="uint32_t" name="file_crc">c</field>
    <field type="char[100]" name="uri">u</field>
  </message>
</messages></mavlink>
"""


@pytest.fixture(scope="module")
def parsed(tmp_path_factory: pytest.TempPathFactory) -> dict[int, object]:
    path = Path(tmp_path_factory.mktemp("xml")) / "ci.xml"
    path.write_text(XML)
    return {m.id: m for m in mavparse.MAVXML(str(path), wire_protocol_version="2.0").message}


@pytest.mark.parametrize("msg_id", [395, 397])
def test_crc_extra_and_layout_are_the_generators(parsed: dict[int, object], msg_id: int) -> None:
    cls = mav.mavlink_map[msg_id]
    m = parsed[msg_id]
    assert cls.crc_extra == m.crc_extra  # type: ignore[attr-defined]
    assert cls.ordered_fieldnames == [f.name for f in m.ordered_fields]  # type: ignore[attr-defined]
    assert cls.unpacker.size == m.wire_length  # type: ignore[attr-defined]
    assert (msg_id, cls.crc_extra) in ((395, 0), (397, 182))  # PX4's generated headers say the same


def test_round_trip_through_the_codec() -> None:
    tx, rx = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    (f,) = rx.decode(tx.encode(mav.MAVLink_component_metadata_message(
        1234, 0xDEADBEEF, b"mftp://etc/extras/component_general.json.xz")))
    assert (f.name, f.msg.time_boot_ms, f.msg.file_crc, f.msg.uri) == (
        "COMPONENT_METADATA", 1234, 0xDEADBEEF, "mftp://etc/extras/component_general.json.xz")
    (g,) = rx.decode(tx.encode(mav.MAVLink_component_information_message(5, 7, b"mftp://a", 0, b"")))
    assert (g.name, g.msg.general_metadata_file_crc, g.msg.general_metadata_uri) == ("COMPONENT_INFORMATION", 7,
                                                                                    "mftp://a")
    assert rx.stats.unknown == 0
