"""User expression tasks: a small typed AST and its printer.

Expressions are written over the robot's kinematic quantities::

    position(tool0)[2] >= 30 cm          # height of a frame, world frame, m
    com[0] in [-5 cm, 5 cm]              # centre of mass x, world frame, m
    q[2] - q[1] == 0                     # joint coordinates, rad (or m)
    norm(position(tool0) - [0.4, 0, 0.3]) <= 10 cm

Atoms: numbers (units allowed, stored SI), ``q``, ``com``, ``position(frame)``
(3-vector, world frame), ``rotation(frame)`` (3x3, world from frame), vector
literals ``[a, b, c]``; operators ``+ - * /``, unary ``-``, indexing ``x[i]`` and
``R[i, j]``; functions ``norm(x)``, ``dot(a, b)``, ``sin``, ``cos``. A constraint is
``lhs == rhs``, ``lhs <= rhs``, ``lhs >= rhs`` or ``e in [lo, hi]``.

Locations are kept on every node but excluded from equality.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .errors import SourceLoc, UNKNOWN_LOC
from .units import format_number

#: functions and the number of arguments they take
FUNCTIONS = {"position": 1, "rotation": 1, "norm": 1, "dot": 2, "sin": 1, "cos": 1}
#: bare names with a meaning of their own
SYMBOLS = ("q", "com")


@dataclass(frozen=True)
class Expr:
    loc: SourceLoc = field(default=UNKNOWN_LOC, compare=False, repr=False, kw_only=True)


@dataclass(frozen=True)
class Num(Expr):
    value: float


@dataclass(frozen=True)
class Sym(Expr):
    """A bare name: ``q``, ``com`` or (as a function argument) a frame name."""

    name: str


@dataclass(frozen=True)
class Call(Expr):
    func: str
    args: tuple[Expr, ...]


@dataclass(frozen=True)
class Index(Expr):
    base: Expr
    indices: tuple[int, ...]


@dataclass(frozen=True)
class BinOp(Expr):
    op: str  # one of + - * /
    lhs: Expr
    rhs: Expr


@dataclass(frozen=True)
class Neg(Expr):
    arg: Expr


@dataclass(frozen=True)
class Vector(Expr):
    items: tuple[Expr, ...]


@dataclass(frozen=True)
class Constraint:
    """``lhs op rhs`` with op in ``== <= >=``, or ``lhs in [lo, hi]`` (op ``in``, rhs None)."""

    op: str
    lhs: Expr
    rhs: Expr | None = None
    lo: Expr | None = None
    hi: Expr | None = None
    loc: SourceLoc = field(default=UNKNOWN_LOC, compare=False, repr=False, kw_only=True)


_PREC = {"+": 1, "-": 1, "*": 2, "/": 2}


def format_expr(e: Expr, parent_prec: int = 0, right: bool = False) -> str:
    """Print an expression so that parsing the text gives back an equal tree."""
    if isinstance(e, Num):
        return format_number(e.value) if e.value >= 0 else f"({format_number(e.value)})"
    if isinstance(e, Sym):
        return e.name
    if isinstance(e, Call):
        return f"{e.func}(" + ", ".join(format_expr(a) for a in e.args) + ")"
    if isinstance(e, Index):
        return format_expr(e.base, 9) + "[" + ", ".join(str(i) for i in e.indices) + "]"
    if isinstance(e, Vector):
        return "[" + ", ".join(format_expr(a) for a in e.items) + "]"
    if isinstance(e, Neg):
        text = "-" + format_expr(e.arg, 3)
        return f"({text})" if parent_prec > 3 else text
    if isinstance(e, BinOp):
        p = _PREC[e.op]
        text = f"{format_expr(e.lhs, p)} {e.op} {format_expr(e.rhs, p, right=True)}"
        if p < parent_prec or (right and p == parent_prec):
            return f"({text})"
        return text
    raise TypeError(f"not an expression node: {e!r}")


def format_constraint(c: Constraint) -> str:
    if c.op == "in":
        return f"{format_expr(c.lhs)} in [{format_expr(c.lo)}, {format_expr(c.hi)}]"
    return f"{format_expr(c.lhs)} {c.op} {format_expr(c.rhs)}"


def walk(e: Expr):
    """Yield every node of an expression, parents first."""
    yield e
    if isinstance(e, Call):
        for a in e.args:
            yield from walk(a)
    elif isinstance(e, Index):
        yield from walk(e.base)
    elif isinstance(e, BinOp):
        yield from walk(e.lhs)
        yield from walk(e.rhs)
    elif isinstance(e, Neg):
        yield from walk(e.arg)
    elif isinstance(e, Vector):
        for a in e.items:
            yield from walk(a)


def constraint_nodes(c: Constraint):
    for part in (c.lhs, c.rhs, c.lo, c.hi):
        if part is not None:
            yield from walk(part)
