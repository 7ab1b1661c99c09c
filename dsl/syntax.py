"""The generic syntax tree shared by both front-ends.

The text parser and the YAML loader both produce these nodes; one schema
(:mod:`lexstack.dsl.schema`) turns them into typed :class:`~lexstack.dsl.spec.Spec`
nodes. That is what makes the two forms say exactly the same things.

Every node has a ``loc`` (where it starts in its file).
"""
from __future__ import annotations

import math

from dataclasses import dataclass

from .errors import SourceLoc


@dataclass(frozen=True)
class Syn:
    loc: SourceLoc

    def describe(self) -> str:
        """How the node reads in an error message ("a name", "a list", ...)."""
        return "a value"


#: integer literals longer than this many digits are not converted to ``int`` (they are far past any
#: bound; Python refuses to convert very long digit strings anyway)
MAX_INT_DIGITS = 400


@dataclass(frozen=True)
class SynNumber(Syn):
    """A number, optionally with a unit as written (``58 mm`` -> value 58.0, unit 'mm').

    ``literal`` is the number exactly as written (sign included), so that an integer is never
    rounded through a float (``9007199254740993`` stays itself) and messages quote what the user wrote.
    """

    value: float
    unit: str | None = None
    is_int: bool = False
    literal: str | None = None

    @property
    def exact(self) -> int | None:
        """The integer written, exactly; None when this is not an integer literal or it has more than
        MAX_INT_DIGITS digits."""
        if not self.is_int:
            return None
        if self.literal is None:
            return int(self.value) if math.isfinite(self.value) else None
        digits = self.literal.lstrip("+-")
        if not digits.isdigit() or len(digits) > MAX_INT_DIGITS:
            return None
        return int(self.literal)

    def describe(self) -> str:
        return f"the number {self.text()}"

    def number_text(self) -> str:
        """The number as written (a very long one abbreviated)."""
        if self.literal is not None:
            t = self.literal
            digits = t.lstrip("+-")
            return t if len(t) <= 40 else f"{t[:len(t) - len(digits) + 12]}... ({len(digits)} digits)"
        # an integer literal too long for a float reads as inf: say so rather than fail
        v = int(self.value) if self.is_int and math.isfinite(self.value) else self.value
        return f"{v}"

    def text(self) -> str:
        n = self.number_text()
        return f"{n} {self.unit}" if self.unit else n


@dataclass(frozen=True)
class SynName(Syn):
    """A bare identifier (link, frame, joint, sensor, keyword value...)."""

    value: str

    def describe(self) -> str:
        return f"the name '{self.value}'"


@dataclass(frozen=True)
class SynString(Syn):
    """A quoted string (text form) or a YAML string that is not a plain name/number."""

    value: str
    quoted: bool = True

    def describe(self) -> str:
        return f"the string '{self.value}'"


@dataclass(frozen=True)
class SynBool(Syn):
    value: bool

    def describe(self) -> str:
        return "true" if self.value else "false"


@dataclass(frozen=True)
class SynList(Syn):
    """``[a, b, c]``; in the text form a trailing unit applies to every bare number inside."""

    items: tuple[Syn, ...]
    unit: str | None = None
    #: where the unit is written (errors about the unit are reported there)
    unit_loc: SourceLoc | None = None

    def describe(self) -> str:
        return f"a list of {len(self.items)} item(s)"


@dataclass(frozen=True)
class SynArg:
    """A keyword argument ``key value`` inside a call or mapping."""

    key: str
    key_loc: SourceLoc
    value: Syn


@dataclass(frozen=True)
class SynCall(Syn):
    """``kind(positional..., key value, ...)`` in text, ``{kind: {key: value}}`` in YAML.

    ``mapping`` is True when the call came from a YAML mapping (no positional args then).
    """

    kind: str
    positional: tuple[Syn, ...]
    keywords: tuple[SynArg, ...]
    mapping: bool = False

    def describe(self) -> str:
        return f"'{self.kind}(...)'"


@dataclass(frozen=True)
class SynMap(Syn):
    """A plain mapping of keys to values (a YAML mapping or a text statement's arguments)."""

    entries: tuple[SynArg, ...]

    def describe(self) -> str:
        return "a mapping"

    def get(self, key: str) -> SynArg | None:
        for e in self.entries:
            if e.key == key:
                return e
        return None


@dataclass(frozen=True)
class SynExpr(Syn):
    """An already-parsed user expression (text form); ``tree`` is an Expr/Constraint node."""

    tree: object


#: words of the text form that cannot name anything (a declaration, task or level)
RESERVED_WORDS = ("robot", "control", "sensor", "contact", "uncertainty", "reference", "level", "hard", "expr",
                  "true", "false", "in")
