"""The ``lexstack`` command: the runtime's commands and, above them, the drivers' (``drive``).

The runtime does not import the drivers (they sit on top of it); this module joins the two."""
from __future__ import annotations

import sys

from lexstack.drivers import cli as driver_cli
from lexstack.runtime import cli as runtime_cli


def main(argv: list[str] | None = None) -> int:
    return runtime_cli.main(argv, extra_commands=(driver_cli.register,))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
