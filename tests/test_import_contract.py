"""The packages' import contract, read from the source (ast; nothing is imported).

- ``controllers`` imports nothing of ours; of third-party packages only numpy, scipy and numba.
- ``link`` imports nothing of ours but ``link``; of third-party packages only pymavlink, pymap3d, pyserial
  and numpy. Its sans-IO core (every module but the transports) imports no socket, asyncio, time,
  threading, selectors, subprocess or serial: it takes bytes and ``now_s`` and returns events and bytes.
- ``sim_vehicle`` imports ``controllers`` and ``link`` (and itself), never ``gcs``.
- ``gcs`` imports ``link`` and, of ``controllers``, only ``controllers.metrics``; nothing of ``sim_vehicle``
  (it starts ``sim-vehicle`` as a process: gcs/sim_process.py, the TUI's --sim).
- Nothing imports ``gcs``.

Every import counts: at module level, inside functions, under ``if TYPE_CHECKING``. Relative imports are
resolved. ``KNOWN_VIOLATIONS`` lists the breaches that exist today and are being fixed; an entry that is
no longer needed fails too, so that the list only shrinks.
"""

from __future__ import annotations

import ast
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
OURS = ("controllers", "link", "sim_vehicle", "gcs")

#: Where each package may reach into ours (a package, or one module of it).
ALLOWED_OURS: dict[str, tuple[str, ...]] = {
    "controllers": ("controllers",),
    "link": ("link",),
    "sim_vehicle": ("sim_vehicle", "controllers", "link"),
    "gcs": ("gcs", "link", "controllers.metrics"),
}
#: Third-party packages a package may import (None: any). Standard-library modules are always allowed,
#: except in link's sans-IO core (SANS_IO_FORBIDDEN).
ALLOWED_THIRD_PARTY: dict[str, frozenset[str] | None] = {
    "controllers": frozenset({"numpy", "scipy", "numba"}),
    "link": frozenset({"pymavlink", "pymap3d", "serial", "numpy"}),
    "sim_vehicle": None,
    "gcs": None,
}
#: link's I/O edge: the only modules of link that may do I/O or read a clock.
LINK_TRANSPORTS = frozenset({"link/transport.py", "link/transport_udp.py", "link/transport_tcp.py",
                             "link/transport_serial.py"})
SANS_IO_FORBIDDEN = frozenset({"socket", "asyncio", "time", "threading", "selectors", "subprocess", "serial"})

#: (file, imported module) breaches known today. gcs.analysis.controller reads the law names from
#: controllers.params; it moves to link.profile (issue 12, item 1), and this entry goes with it.
KNOWN_VIOLATIONS: frozenset[tuple[str, str]] = frozenset()


def modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path) -> Iterator[tuple[int, str]]:
    """(line, absolute module name) of every import in ``path``; ``from m import n`` gives m.n and m."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            yield node.lineno, module
            for alias in node.names:  # from gcs import client: gcs.client may itself be a module
                yield node.lineno, f"{module}.{alias.name}"


def within(module: str, allowed: str) -> bool:
    return module == allowed or module.startswith(allowed + ".")


def breaches(path: Path) -> Iterator[tuple[str, str, str]]:
    """(file:line, imported module, the rule it breaks) for every import of ``path`` against the contract."""
    rel = path.relative_to(ROOT).as_posix()
    package = rel.split("/", 1)[0]
    third_party = ALLOWED_THIRD_PARTY[package]
    sans_io = package == "link" and rel not in LINK_TRANSPORTS
    for line, module in imports(path):
        top = module.split(".", 1)[0]
        where = f"{rel}:{line}"
        if top in OURS:
            if top == "gcs" and package != "gcs":
                yield where, module, "nothing imports gcs"
            elif not any(within(module, a) or within(a, module) for a in ALLOWED_OURS[package]):
                yield where, module, f"{package} may import of ours only {', '.join(ALLOWED_OURS[package])}"
        elif top in sys.stdlib_module_names or top == "__future__":
            if sans_io and top in SANS_IO_FORBIDDEN:
                yield where, module, "link's sans-IO core does no I/O and reads no clock"
        elif third_party is not None and top not in third_party:
            yield where, module, f"{package} may import only {', '.join(sorted(third_party))} of third parties"


def contract_breaches() -> tuple[list[str], set[tuple[str, str]]]:
    """The breaches not in KNOWN_VIOLATIONS (as readable lines), and the known ones that were seen."""
    found: list[str] = []
    seen: set[tuple[str, str]] = set()
    for package in OURS:
        for path in modules(package):
            rel = path.relative_to(ROOT).as_posix()
            for where, module, rule in breaches(path):
                known = {(f, m) for f, m in KNOWN_VIOLATIONS if f == rel and within(module, m)}
                if known:
                    seen |= known
                else:
                    found.append(f"{where}: imports {module}: {rule}")
    return found, seen


def test_every_package_keeps_its_import_contract() -> None:
    found, _ = contract_breaches()
    assert not found, "import contract broken:\n" + "\n".join(found)


def test_known_violations_are_still_there() -> None:
    """A fixed breach leaves the list: otherwise its entry would excuse the next one."""
    _, seen = contract_breaches()
    assert seen == KNOWN_VIOLATIONS, f"no longer found, remove from KNOWN_VIOLATIONS: {KNOWN_VIOLATIONS - seen}"


def test_the_contract_reads_every_module() -> None:
    """The walk finds the packages' modules and their imports (a wrong ROOT would check nothing)."""
    for package in OURS:
        paths = modules(package)
        assert paths, package
        assert any(any(within(m, package) for _, m in imports(p)) for p in paths), package
    assert (ROOT / "link" / "codec.py") in modules("link")
    assert all((ROOT / rel).is_file() for rel in LINK_TRANSPORTS)


@pytest.mark.parametrize(("rel", "source", "rule"), [
    ("controllers/x.py", "import link.codec\n", "controllers may import of ours only controllers"),
    ("controllers/x.py", "import matplotlib\n", "controllers may import only"),
    ("link/x.py", "from sim_vehicle.physics import plant\n", "link may import of ours only link"),
    ("link/codec2.py", "import time\n", "sans-IO core"),
    ("link/params/x.py", "from asyncio import sleep\n", "sans-IO core"),
    ("link/mission/x.py", "def f():\n    import socket\n", "sans-IO core"),
    ("sim_vehicle/x.py", "from gcs.client import Vehicle\n", "nothing imports gcs"),
    ("gcs/x.py", "from controllers.params import LAW_NAMES\n", "gcs may import of ours only"),
    ("gcs/x.py", "import sim_vehicle.cli\n", "gcs may import of ours only"),
    ("gcs/tui/x.py", "from ...sim_vehicle import cli\n", "gcs may import of ours only"),
])
def test_a_breach_is_reported(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, rel: str, source: str,
                              rule: str) -> None:
    """Each rule catches its breach (in a scratch tree laid out like ours)."""
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    path = tmp_path / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(source)
    assert [r for _, _, r in breaches(path) if rule in r], list(breaches(path))


@pytest.mark.parametrize(("rel", "source"), [
    ("link/transport_udp.py", "import asyncio\nimport socket\nfrom link.errors import TransportError\n"),
    ("gcs/x.py", "from controllers.metrics import hover_score\nimport socket\nfrom link import profile\n"),
    ("gcs/tui/x.py", "from ..client import Vehicle\nfrom . import models\n"),
    ("sim_vehicle/x.py", "from controllers import smc\nfrom link.profile import Ctl\nimport scipy\n"),
    ("controllers/x.py", "import numpy as np\nimport threading\nfrom controllers._jit import njit\n"),
])
def test_allowed_imports_pass(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, rel: str, source: str) -> None:
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    path = tmp_path / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(source)
    assert list(breaches(path)) == []
