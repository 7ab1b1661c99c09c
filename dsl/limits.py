"""Bounds on what a spec or scenario file may be, so that no input crashes or hangs a reader.

* size: at most ``MAX_SOURCE_BYTES`` bytes;
* nesting: brackets ``[ { (`` at most ``MAX_NESTING`` deep (the parsers are recursive);
* YAML aliases: a document expands to at most ``MAX_YAML_NODES`` nodes (a "billion laughs"
  document of a few lines would otherwise expand to billions).

A file beyond a bound is a SpecError at the position where it is crossed.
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


def check_nesting(text: str, source, line_offset: int = 0, col_offset: int = 0, **kw) -> None:
    """Raise a SpecError at the first bracket deeper than MAX_NESTING (``source``: a SourceText;
    the offsets place ``text`` inside it, for strings embedded in YAML)."""
    from .errors import Reporter, SourceLoc
    at = nesting_overflow(text, **kw)
    if at is None:
        return
    line, column = line_column(text, at)
    loc = SourceLoc(source.name, line + line_offset, column + (col_offset if line == 1 else 0))
    raise Reporter(source).fail(loc, f"brackets nested deeper than {MAX_NESTING} levels",
                                hint="nothing in a spec needs that much nesting")


def too_deep(source, line: int = 1, column: int = 1):
    """The SpecError for input whose nesting exhausted a recursive parser anyway."""
    from .errors import Reporter, SourceLoc
    return Reporter(source).fail(SourceLoc(source.name, line, column), "the input is nested too deeply to parse",
                                 hint=f"keep brackets and indentation under {MAX_NESTING} levels")
