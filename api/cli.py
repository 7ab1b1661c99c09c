"""The ``lexstack`` command: the runtime's commands and, above them, the drivers' (``drive``).

The runtime does not import the drivers (they sit on top of it); this module joins the two."""
from __future__ import annotations

import sys

from lexstack.drivers import cli as driver_cli
from lexstack.runtime import cli as runtime_cli


#: the commands of the layers above the runtime
EXTRA_COMMANDS = (driver_cli.register,)


def build_parser():
    """The parser of every ``lexstack`` command."""
    return runtime_cli.build_parser(EXTRA_COMMANDS)


def main(argv: list[str] | None = None) -> int:
    return runtime_cli.main(argv, extra_commands=EXTRA_COMMANDS)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
