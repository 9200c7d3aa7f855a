"""A console script's ``main(argv)`` called in-process, seen as the shell sees it.

Argument-validation tests use this instead of spawning the script: the same exit code and the same
stderr line, without a process start (and its imports) per case. A few tests still run the real console
scripts end to end (tests/interop/test_process.py, tests/gcs/test_tui.py).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from os import PathLike

import pytest


def call_main(main: Callable[[list[str]], int], argv: Sequence[str | PathLike[str]],
              capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``main(argv)``; a SystemExit (argparse's errors) gives its code."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exc:  # sys.exit(n), parser.exit(n, message): the message is already on stderr
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    out, err = capsys.readouterr()
    return code, out, err
