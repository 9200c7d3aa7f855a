"""STATUSTEXT chunking (MAVLink 2 ``id``/``chunk_seq``, as PX4 sends long texts) and joining them again."""

from __future__ import annotations

import pytest

from link.codec import Codec
from link.statustext import StatusTextIds, StatusTextJoiner, statustext_messages

LONG = "Gust denied: gust speeds need 0 <= min <= max <= 30 m/s, got 5..3"  # 64 characters


def wire(msgs):  # noqa: ANN001, ANN201 - through a real encode/decode, as a receiver sees them
    tx, rx = Codec(sysid=1, compid=1), Codec(sysid=255, compid=190)
    return [f.msg for m in msgs for f in rx.decode_datagram(tx.encode(m))]


def test_a_short_text_is_one_message_with_id_0() -> None:
    (m,) = wire(statustext_messages(4, "Takeoff complete", 9))
    assert (m.id, m.chunk_seq) == (0, 0) and m.text == "Takeoff complete"
    assert StatusTextJoiner().feed(m) == "Takeoff complete"


def test_a_long_text_goes_in_chunks_and_is_joined_whole() -> None:
    msgs = wire(statustext_messages(4, LONG, 7))
    assert [(m.id, m.chunk_seq) for m in msgs] == [(7, 0), (7, 1)]
    assert len(msgs[0].text) == 50 and msgs[0].text + msgs[1].text == LONG
    joiner = StatusTextJoiner()
    assert [joiner.feed(m, (1, 1)) for m in msgs] == [None, LONG]


def test_a_multiple_of_50_ends_with_an_empty_chunk() -> None:
    msgs = wire(statustext_messages(6, "x" * 100, 3))
    assert [len(m.text) for m in msgs] == [50, 50, 0]
    joiner = StatusTextJoiner()
    assert [joiner.feed(m) for m in msgs][-1] == "x" * 100


def test_a_lost_chunk_leaves_a_mark_and_senders_do_not_mix() -> None:
    a, b = wire(statustext_messages(4, "a" * 120, 5)), wire(statustext_messages(4, "b" * 60, 5))
    joiner = StatusTextJoiner()
    assert joiner.feed(b[0], "other sender") is None  # same id, another sender: kept apart
    assert joiner.feed(a[0], "vehicle") is None
    assert joiner.feed(a[2], "vehicle") == "a" * 50 + " ... " + "a" * 20  # chunk 1 lost
    assert joiner.feed(b[1], "other sender") == "b" * 60


def test_ids_are_never_0_and_wrap() -> None:
    ids = StatusTextIds()
    first = [ids.next() for _ in range(3)]
    for _ in range(0xFFFF - 3):
        ids.next()
    assert first == [1, 2, 3] and ids.next() == 1
    with pytest.raises(ValueError, match="1..65535"):
        statustext_messages(4, LONG, 0)


def test_a_long_text_goes_as_ascii_so_no_character_is_split() -> None:
    text = "gust vertical speed must be within ±10 m/s at 5° east, got 10.5"
    joiner = StatusTextJoiner()
    joined = [joiner.feed(m) for m in wire(statustext_messages(4, text, 2))]
    assert joined[-1] == "gust vertical speed must be within +/-10 m/s at 5? east, got 10.5"
