"""Command line of ``gcs``. The ground station is the subject of a later issue."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    print("gcs: the ground station is not part of this build yet", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
