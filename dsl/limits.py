"""Bounds on what a spec or scenario file may be, so that no input crashes or hangs a reader.

* size: at most ``MAX_SOURCE_BYTES`` bytes;
* nesting: brackets ``[ { (`` at most ``MAX_NESTING`` deep (the parsers are recursive);
* YAML aliases: a document expands to at most ``MAX_YAML_NODES`` nodes (a "billion laughs"
  document of a few lines would otherwise expand to billions).

A file beyond a bound is a SpecError at the position where it is crossed (raised by
:func:`lexstack.dsl.errors.check_nesting` and :func:`~lexstack.dsl.errors.too_deep`; this module
imports nothing of ours).
"""
from __future__ import annotations

MAX_SOURCE_BYTES = 1_000_000
MAX_NESTING = 64
MAX_YAML_NODES = 100_000

_OPEN, _CLOSE = "[{(", "]})"


def nesting_overflow(text: str, *, quotes: str = "\"'", comment: str | None = "#") -> int | None:
    """The offset of the first bracket that opens deeper than MAX_NESTING, outside quoted strings
    and comments; None when the text stays within the bound."""
    depth = 0
    quote = None
    i, n = 0, len(text)
    while i < n:
        ch = text[i]
        if quote is not None:
            if ch == "\\" and quote == '"':
                i += 2
                continue
            if ch == quote:
                quote = None
        elif ch in quotes:
            quote = ch
        elif comment is not None and ch == comment and (i == 0 or text[i - 1].isspace()):
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif ch in _OPEN:
            depth += 1
            if depth > MAX_NESTING:
                return i
        elif ch in _CLOSE:
            depth = max(0, depth - 1)
        i += 1
    return None


def line_column(text: str, offset: int) -> tuple[int, int]:
    """1-based (line, column) of a character offset."""
    line = text.count("\n", 0, offset) + 1
    return line, offset - (text.rfind("\n", 0, offset) + 1) + 1
