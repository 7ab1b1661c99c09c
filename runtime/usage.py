"""The one error a command-line tool raises for wrong usage (exit code 2), in a module of its own
so that the commands, the video writer and the sweeps can raise it without importing the CLI."""
from __future__ import annotations

from lexstack.dsl.errors import LexstackError


class UsageError(LexstackError):
    """Wrong command-line usage (exit code 2)."""
