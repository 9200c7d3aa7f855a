"""The two lanes of tests/conftest.py: what marks a test 'process', and the guard on the others.

These tests run unmarked, so the guard is on while they run. They avoid writing the names the marker
looks for (that would mark them 'process' and switch the guard off): the process module is reached as
``sys.modules[SP]`` and the socket class under another name.
"""

from __future__ import annotations

import importlib
import sys
from socket import AF_INET, AF_UNIX, SOCK_DGRAM, socketpair
from socket import socket as Sock

import pytest

from tests import conftest

SP = "sub" "process"  # the module's name, not written as one word (see the docstring)
importlib.import_module(SP)


def _pure(x: float) -> float:
    return 2.0 * x


def _opens_a_socket() -> None:
    with conftest.socket.socket(AF_INET, SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))


def _calls_a_helper_that_opens_one() -> None:
    _opens_a_socket()


def _uses_a_fixture_name(vehicle_process: object) -> None:
    print(vehicle_process)


#: Reached through a dict so that the tests below do not name (and so follow) the helpers themselves.
HELPERS = {"pure": _pure, "opens": _opens_a_socket, "indirect": _calls_a_helper_that_opens_one,
           "fixture": _uses_a_fixture_name}


@pytest.mark.parametrize(("name", "process"), [("pure", False), ("opens", True), ("indirect", True),
                                               ("fixture", True)])
def test_what_marks_a_test_process(name: str, process: bool) -> None:
    assert conftest._uses_process(HELPERS[name], set(), 3) is process


def test_a_helper_beyond_the_depth_is_not_followed() -> None:
    assert conftest._uses_process(HELPERS["indirect"], set(), 0) is False


def test_this_test_is_in_the_fast_lane(request: pytest.FixtureRequest) -> None:
    assert request.node.get_closest_marker("process") is None
    assert request.node.get_closest_marker("slow") is None


def test_the_guard_refuses_an_ip_socket() -> None:
    with Sock(AF_INET, SOCK_DGRAM) as s, pytest.raises(AssertionError, match="not marked 'process'"):
        s.bind(("127.0.0.1", 0))


def test_the_guard_refuses_a_process() -> None:
    with pytest.raises(AssertionError, match="starts a process but is not marked 'process'"):
        sys.modules[SP].run(["true"], check=False)


def test_the_guard_lets_unix_sockets_through() -> None:
    """asyncio's event loop wakes itself through a socketpair: in-memory async tests need it."""
    a, b = socketpair()
    with a, b:
        assert a.family == AF_UNIX
        a.sendall(b"x")
        assert b.recv(1) == b"x"
