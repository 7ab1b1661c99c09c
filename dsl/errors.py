"""Source positions, diagnostics and the single exception root of the spec language.

Every error a user can cause with a spec or scenario file is a :class:`SpecError`.
It carries one or more :class:`Diagnostic` records, each naming a file, a 1-based
line and column, a message, what was expected and, where it helps, the valid
choices and a "did you mean" hint. ``str(err)`` renders them compiler style:

    specs/ur5_skin.stack:4:36: error: unknown link 'upper_arm_lnk'
        sensor skin = proximity_ring(link upper_arm_lnk, cells 8)
                                          ^
      expected: a link of robot 'ur5'
      hint: did you mean 'upper_arm_link'?
"""
from __future__ import annotations

import difflib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

from .limits import MAX_NESTING, MAX_SOURCE_BYTES, line_column, nesting_overflow


@dataclass(frozen=True)
class SourceLoc:
    """A position in a source file: ``file`` as given by the user, 1-based ``line`` and ``column``."""

    file: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


UNKNOWN_LOC = SourceLoc("<unknown>", 0, 0)


@dataclass(frozen=True)
class Diagnostic:
    """One problem found in a source file."""

    loc: SourceLoc
    message: str
    expected: str | None = None
    choices: tuple[str, ...] = ()
    hint: str | None = None
    source_line: str | None = None
    severity: str = "error"
    """``"error"`` (the input is rejected) or ``"warning"`` (accepted, but probably not what was meant)."""

    def render(self) -> str:
        out = [f"{self.loc}: {self.severity}: {self.message}"]
        if self.source_line is not None and self.loc.line > 0:
            text = self.source_line.rstrip("\n").expandtabs(1)
            out.append("    " + text)
            out.append("    " + " " * max(self.loc.column - 1, 0) + "^")
        if self.expected:
            out.append(f"  expected: {self.expected}")
        if self.choices:
            shown = list(self.choices[:40])
            more = len(self.choices) - len(shown)
            out.append("  valid choices: " + ", ".join(shown) + (f", ... ({more} more)" if more > 0 else ""))
        if self.hint:
            out.append(f"  hint: {self.hint}")
        return "\n".join(out)

    def as_json(self) -> dict:
        hint = self.hint
        if hint is None and self.choices:
            hint = "valid choices: " + ", ".join(self.choices[:40])
        return {
            "file": self.loc.file,
            "line": self.loc.line,
            "column": self.loc.column,
            "message": self.message if not self.expected else f"{self.message} (expected {self.expected})",
            "hint": hint,
        }


class LexstackError(Exception):
    """Root of every error lexstack raises on purpose: ``except LexstackError`` catches them all.

    Each subclass says where it comes from (a spec, a robot file, the compiler, the controller's
    inputs, ...); the command-line interface turns any of them into a message and an exit code."""


class SpecError(LexstackError):
    """Raised for any invalid spec or scenario content; holds one or more diagnostics."""

    def __init__(self, diagnostics: Sequence[Diagnostic]):
        if not diagnostics:
            raise ValueError("SpecError needs at least one diagnostic")
        self.diagnostics: tuple[Diagnostic, ...] = tuple(diagnostics)
        super().__init__(self.render())

    @property
    def first(self) -> Diagnostic:
        return self.diagnostics[0]

    def render(self) -> str:
        return "\n".join(d.render() for d in self.diagnostics)

    def __str__(self) -> str:  # pragma: no cover - trivial
        return self.render()


class SpecWarning(UserWarning):
    """Issued (with :func:`warnings.warn`) for input that is valid but probably not what was meant,
    e.g. a bare ``scale 50`` (5000 %) where a fraction is expected. ``.diagnostic`` has its position.

    The command line prints these like errors, with ``warning:``, and does not fail; a program can
    turn them into errors with ``warnings.simplefilter("error", lexstack.SpecWarning)``."""

    def __init__(self, diagnostic: Diagnostic):
        self.diagnostic = diagnostic
        super().__init__(diagnostic.render())


def suggest(word: str, choices: Iterable[str]) -> str | None:
    """Return a "did you mean" hint for ``word`` among ``choices``, or None."""
    pool = list(dict.fromkeys(choices))
    scored = sorted(((difflib.SequenceMatcher(None, word, c).ratio(), c) for c in pool), reverse=True)
    close = [c for r, c in scored if r >= 0.6 and r >= scored[0][0] - 0.1][:3] if scored else []
    if not close:
        lowered = {c.lower(): c for c in pool}
        if word.lower() in lowered:
            close = [lowered[word.lower()]]
    if not close:
        return None
    if len(close) == 1:
        return f"did you mean '{close[0]}'?"
    return "did you mean " + " or ".join(f"'{c}'" for c in close) + "?"


@dataclass
class SourceText:
    """The text of one source file, kept so diagnostics can quote the offending line."""

    name: str
    text: str
    _lines: list[str] = field(default_factory=list, init=False, repr=False)

    def __post_init__(self) -> None:
        self._lines = self.text.splitlines()

    def line(self, n: int) -> str | None:
        if 1 <= n <= len(self._lines):
            return self._lines[n - 1]
        return None

    def loc(self, line: int, column: int) -> SourceLoc:
        return SourceLoc(self.name, line, column)


class Reporter:
    """Collects diagnostics for one source so that several problems are reported at once."""

    def __init__(self, source: SourceText | None = None, sources: dict[str, SourceText] | None = None):
        self.sources: dict[str, SourceText] = dict(sources or {})
        if source is not None:
            self.sources[source.name] = source
        self.diagnostics: list[Diagnostic] = []

    def add_source(self, source: SourceText) -> None:
        self.sources[source.name] = source

    def error(
        self,
        loc: SourceLoc,
        message: str,
        *,
        expected: str | None = None,
        choices: Iterable[str] = (),
        hint: str | None = None,
        near: str | None = None,
    ) -> None:
        """Record a problem. With ``near`` (the offending word) and ``choices``, a suggestion is derived."""
        choice_t = tuple(choices)
        if hint is None and near is not None and choice_t:
            hint = suggest(near, choice_t)
        src = self.sources.get(loc.file)
        line = src.line(loc.line) if src is not None else None
        self.diagnostics.append(Diagnostic(loc, message, expected, choice_t, hint, line))

    def warn(self, loc: SourceLoc, message: str, *, hint: str | None = None) -> None:
        """Issue a :class:`SpecWarning`: the input is accepted, but probably not what was meant."""
        src = self.sources.get(loc.file)
        line = src.line(loc.line) if src is not None else None
        warnings.warn(SpecWarning(Diagnostic(loc, message, None, (), hint, line, "warning")), stacklevel=2)

    def fail(self, loc: SourceLoc, message: str, **kw) -> "SpecError":
        """Record a problem and return the SpecError holding everything collected so far."""
        self.error(loc, message, **kw)
        return SpecError(self.diagnostics)

    def raise_if_any(self) -> None:
        if self.diagnostics:
            raise SpecError(self.diagnostics)


def read_source(path: str | Path) -> SourceText:
    """Read a spec/scenario file, turning I/O problems into a SpecError."""
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_SOURCE_BYTES:
            # at the character holding byte MAX_SOURCE_BYTES + 1, where the bound is crossed
            with p.open("rb") as f:
                head = f.read(MAX_SOURCE_BYTES + 1)
            k = MAX_SOURCE_BYTES
            while k > 0 and k < len(head) and head[k] & 0xC0 == 0x80:   # back to the start of its character
                k -= 1
            before = head[:k].decode("utf-8", errors="replace")
            line, column = line_column(before, len(before))
            raise SpecError([Diagnostic(SourceLoc(str(path), line, column),
                                        f"file is {size:,} bytes; specs and scenarios are limited to "
                                        f"{MAX_SOURCE_BYTES:,} (this is byte {MAX_SOURCE_BYTES + 1:,})",
                                        hint="a spec or scenario is a short text; keep data in other files")])
        data = p.read_bytes()
    except FileNotFoundError:
        raise SpecError([Diagnostic(SourceLoc(str(path), 0, 0), "file not found")]) from None
    except IsADirectoryError:
        raise SpecError([Diagnostic(SourceLoc(str(path), 0, 0), "is a directory, not a spec file")]) from None
    except OSError as exc:
        raise SpecError([Diagnostic(SourceLoc(str(path), 0, 0), f"cannot read file: {exc.strerror}")]) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[:exc.start].decode("utf-8", errors="replace")
        line, column = line_column(before, len(before))
        shown = data.decode("utf-8", errors="replace").splitlines()
        raise SpecError([Diagnostic(SourceLoc(str(path), line, column),
                                    f"not UTF-8 text: byte 0x{data[exc.start]:02x} ({exc.reason})",
                                    hint="save the file as UTF-8",
                                    source_line=shown[line - 1] if line <= len(shown) else None)]) from None
    return SourceText(str(path), text)


def check_nesting(text: str, source, line_offset: int = 0, col_offset: int = 0, **kw) -> None:
    """Raise a SpecError at the first bracket deeper than MAX_NESTING (``source``: a SourceText;
    the offsets place ``text`` inside it, for strings embedded in YAML)."""
    at = nesting_overflow(text, **kw)
    if at is None:
        return
    line, column = line_column(text, at)
    loc = SourceLoc(source.name, line + line_offset, column + (col_offset if line == 1 else 0))
    raise Reporter(source).fail(loc, f"brackets nested deeper than {MAX_NESTING} levels",
                                hint="nothing in a spec needs that much nesting")


def too_deep(source, line: int = 1, column: int = 1):
    """The SpecError for input whose nesting exhausted a recursive parser anyway."""
    return Reporter(source).fail(SourceLoc(source.name, line, column), "the input is nested too deeply to parse",
                                 hint=f"keep brackets and indentation under {MAX_NESTING} levels")
