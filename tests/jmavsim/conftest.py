"""Our autopilot against jMAVSim, PX4's Java simulator (``make test-jmavsim``).

jMAVSim is not part of this repository (README "Against jMAVSim" says how to build its jar from PX4's source
tree). These tests run only when ``JMAVSIM_JAR`` names the built ``jmavsim_run.jar`` (next to the ``mavlink/``
and ``models/`` folders that ``ant create_run_jar copy_res`` puts there), ``java`` is on PATH, *and*
``JMAVSIM_NETNS=1`` says they run in a private network namespace, as ``make test-jmavsim`` arranges: jMAVSim's
``-tcp 127.0.0.1:PORT`` listens on every interface (``TCPMavLinkPort`` binds the wildcard address), which a
private namespace keeps off the machine's network. Otherwise every test here is skipped, and says why.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

JMAVSIM_JAR = os.environ.get("JMAVSIM_JAR", "")
IN_NETNS = os.environ.get("JMAVSIM_NETNS") == "1"


def jmavsim_skip_reason() -> str | None:
    if not JMAVSIM_JAR:
        return "JMAVSIM_JAR is not set (jMAVSim's built jmavsim_run.jar; README): jMAVSim flights skipped"
    jar = Path(JMAVSIM_JAR)
    if not jar.is_file():
        return f"JMAVSIM_JAR={JMAVSIM_JAR} is not a file: jMAVSim flights skipped"
    if not (jar.parent / "mavlink" / "message_definitions" / "common.xml").is_file():
        return f"no mavlink/message_definitions/common.xml next to {jar} (run `ant copy_res`): skipped"
    if shutil.which("java") is None:
        return "java is not on PATH: jMAVSim flights skipped"
    if not IN_NETNS:
        return "not in a private network namespace (jMAVSim listens on every interface): run `make test-jmavsim`"
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    reason = jmavsim_skip_reason()
    if reason is None:
        return
    for item in items:
        if "tests/jmavsim/" in str(item.fspath).replace(os.sep, "/"):
            item.add_marker(pytest.mark.skip(reason=reason))
