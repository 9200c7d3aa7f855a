"""link.component_metadata: MAVLink's CRC32, xz, the general and parameter JSON, a parameter's checks."""

from __future__ import annotations

import json
import lzma
import math
from dataclasses import replace

import pytest

from link.component_metadata import (
    MetadataError,
    MetadataType,
    ParamMeta,
    compress,
    crc32,
    crc_matches,
    decompress,
    general_json,
    mftp_path,
    parameters_json,
    parse_general,
    parse_parameters,
)


def _px4_crc(buf: bytes) -> int:
    """PX4's generate_crc.py, verbatim in substance: table-driven, polynomial 0x1db710640 >> 1, initial 0."""
    table = []
    for i in range(256):
        k = i
        for _ in range(8):
            k = (k ^ 0x1DB710640) >> 1 if k & 1 else k >> 1
        table.append(k)
    crc = 0
    for b in buf:
        crc = (crc >> 8) ^ table[(crc & 0xFF) ^ b]
    return crc


@pytest.mark.parametrize("data", [b"", b"a", b'{"version": 1}', bytes(range(256)) * 3])
def test_crc32_is_pxs4s_not_zlibs(data: bytes) -> None:
    assert crc32(data) == _px4_crc(data)


def test_crc_matches_either_the_file_or_its_decompressed_form() -> None:
    raw = b'{"version": 1, "metadataTypes": []}'
    xz = compress(raw)
    assert crc_matches(xz, "g.json.xz", crc32(xz)) and crc_matches(xz, "g.json.xz", crc32(raw))
    assert not crc_matches(xz, "g.json.xz", crc32(raw) ^ 1)
    assert crc_matches(xz, "g.json.xz", None)


@pytest.mark.parametrize(("data", "words"), [(b"this is not an xz file, only text", "not a valid xz"),
                                             (compress(b"x" * 5000)[:-9], "truncated"), (b"", "truncated")])
def test_bad_xz_is_one_clear_error(data: bytes, words: str) -> None:
    with pytest.raises(MetadataError, match=words):
        decompress(data, "p.json.xz")


def test_a_decompression_bomb_is_refused() -> None:
    with pytest.raises(MetadataError, match="larger than"):
        decompress(lzma.compress(b"\0" * (17 * 1024 * 1024), format=lzma.FORMAT_XZ))


def test_mftp_uris() -> None:
    assert mftp_path("mftp://etc/extras/a.json.xz") == ("etc/extras/a.json.xz", None)
    assert mftp_path("mftp://[;comp=25]etc/x") == ("etc/x", 25)
    for bad in ("https://px4-travis.s3.amazonaws.com/p.json.xz", "mftp://", "mftp://[;comp=x]a"):
        with pytest.raises(MetadataError):
            mftp_path(bad)


def test_general_round_trip_and_bad_shapes() -> None:
    types = [MetadataType(1, "mftp://etc/extras/parameters.json.xz", 3871467043), MetadataType(4, "https://x")]
    assert parse_general(general_json(types)) == types
    for bad, words in ((b"[]", "not a JSON object"), (b"{", "not valid JSON"), (b'{"version": 1}', "metadataTypes"),
                       (b'{"metadataTypes": [{"type": "1", "uri": "x"}]}', "integer type"),
                       (b'{"metadataTypes": [{"type": 1, "uri": "x", "fileCrc": -1}]}', "CRC32")):
        with pytest.raises(MetadataError, match=words):
            parse_general(bad)


LAW = ParamMeta("CTL_LAW", "Int32", "Control law", default=2, min=0, max=3,
                values=((0, "CSMC"), (1, "TSTA"), (2, "ASTRL"), (3, "PID")))
ALT = ParamMeta("MIS_TAKEOFF_ALT", "Float", "Takeoff height", units="m", default=2.5, min=0.3, max=100.0)


def test_parameter_round_trip_in_pxs4s_shape() -> None:
    text = parameters_json([LAW, ALT])
    doc = json.loads(text)
    assert doc["version"] == 1 and doc["parameters"][0] == {
        "name": "CTL_LAW", "type": "Int32", "shortDesc": "Control law", "default": 2, "min": 0, "max": 3,
        "values": [{"value": 0, "description": "CSMC"}, {"value": 1, "description": "TSTA"},
                   {"value": 2, "description": "ASTRL"}, {"value": 3, "description": "PID"}],
        "group": "Standard", "category": "Standard"}
    std = {"group": "Standard", "category": "Standard"}  # written where none is given, as PX4's files have them
    assert parse_parameters(text) == {"CTL_LAW": replace(LAW, **std), "MIS_TAKEOFF_ALT": replace(ALT, **std)}


@pytest.mark.parametrize(("text", "words"), [
    (b'{"parameters": {}}', "no parameters list"),
    (b'{"parameters": [{"type": "Float"}]}', r"parameters\[0\]: not an object with a name"),
    (b'{"parameters": [{"name": "A", "min": "0"}]}', "A.min is not a number"),
    (b'{"parameters": [{"name": "A", "shortDesc": 3}]}', "A.shortDesc is not a string"),
    (b'{"parameters": [{"name": "A", "values": [{"description": "x"}]}]}', r"parameters\[0\]"),
])
def test_bad_parameter_files_are_one_clear_error(text: bytes, words: str) -> None:
    with pytest.raises(MetadataError, match=words):
        parse_parameters(text)


def test_checks_and_parsing_by_value_or_name() -> None:
    assert LAW.parse("1") == 1 and LAW.parse("pid") == 3 and LAW.parse(" Ast ") == 2 and LAW.parse("TSTA") == 1
    for text, words in (("7", "above its maximum 3"), ("1.5", "is an integer"), ("nan", "not a finite"),
                        ("foo", "is none of its values"), ("", "is none of its values")):
        with pytest.raises(ValueError, match=words):
            LAW.parse(text)
    gap = ParamMeta("G", "Int32", values=((0, "Off"), (5, "On")))
    with pytest.raises(ValueError, match="not one of its values"):
        gap.parse("3")
    two = ParamMeta("T", "Int32", values=((0, "Position"), (1, "Posture")))
    with pytest.raises(ValueError, match="matches several"):
        two.parse("pos")
    assert ALT.parse("3.5") == 3.5 and ALT.check(math.inf) and "below its minimum 0.3" in ALT.check(0.1)
