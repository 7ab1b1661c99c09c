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
    """A number, SI; ``unit`` is the unit it was written in (None: a bare number), kept so that its
    dimension can be checked against what it is added to or compared with."""

    value: float
    unit: str | None = field(default=None, compare=False, repr=False, kw_only=True)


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
    #: where each index is written (errors about an index are reported there)
    index_locs: tuple[SourceLoc, ...] = field(default=(), compare=False, repr=False, kw_only=True)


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


def constant_value(e: Expr) -> float | None:
    """The value of a number written as one (``5 cm``, ``-5 cm``), or None for anything else."""
    if isinstance(e, Num):
        return e.value
    if isinstance(e, Neg):
        inner = constant_value(e.arg)
        return -inner if inner is not None else None
    return None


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


# -- dimensions ----------------------------------------------------------------------------
#
# Each value of an expression has a dimension where it is plain to see: a number written with a
# unit has its unit's, ``com`` and ``position(frame)`` are lengths, rotation entries plain numbers,
# ``q[i]`` an angle or a length by joint type (known once the robot is). A bare number has none (it
# is SI for whatever it meets). A vector's dimension is a tuple, one per component.

def _description(d) -> str:
    return d.description if d is not None else "a number"


class DimensionProblem(Exception):
    """Two quantities of different dimensions meet (added, subtracted or compared)."""

    def __init__(self, loc: SourceLoc, message: str, unit: str | None = None):
        super().__init__(message)
        self.loc, self.message, self.unit = loc, message, unit


def _elem(d, i: int):
    if isinstance(d, tuple):
        return d[i] if 0 <= i < len(d) else None
    return d


def _clash(a, b, index: int | None = None):
    """(component index or None, a's, b's) for the first pair of known, different dimensions of two
    values (elementwise), or None."""
    if a is None or b is None:
        return None
    if isinstance(a, tuple) or isinstance(b, tuple):
        n = max(len(a) if isinstance(a, tuple) else 0, len(b) if isinstance(b, tuple) else 0)
        for i in range(n):
            hit = _clash(_elem(a, i), _elem(b, i), i)
            if hit is not None:
                return hit
        return None
    return (index, a, b) if a != b else None


def _uniform(d):
    """One dimension for a whole value (a tuple whose known components agree), or None."""
    if not isinstance(d, tuple):
        return d
    known = {x for x in d if x is not None}
    return known.pop() if len(known) == 1 and None not in d else None


def _scale(a, b, divide: bool = False):
    """Dimension of a * b (or a / b): a bare number or a plain number scales; anything else is a
    dimension the language does not name (unknown)."""
    from .units import DIMENSIONLESS
    if isinstance(a, tuple) or isinstance(b, tuple):
        n = max(len(x) for x in (a, b) if isinstance(x, tuple))
        return tuple(_scale(_elem(a, i), _elem(b, i), divide) for i in range(n))
    if b is None or b == DIMENSIONLESS:
        # (a bare factor times a plain number can be anything: 0.1 * rotation(f)[2, 2] may be metres)
        return a if (b is not None or a != DIMENSIONLESS) else None
    if divide:
        return DIMENSIONLESS if a == b else None
    if a is None:
        return b if b != DIMENSIONLESS else None
    return b if a == DIMENSIONLESS else None


def _written(e, index: int | None = None) -> tuple[Num, str, object] | None:
    """(the number, its unit, the unit's dimension) when ``e`` (or its component ``index``, in a vector
    literal) is a number written with a unit."""
    from .units import UNITS
    while isinstance(e, Neg):
        e = e.arg
    if isinstance(e, Vector) and index is not None and 0 <= index < len(e.items):
        return _written(e.items[index])
    if isinstance(e, Num) and e.unit is not None and e.unit in UNITS:
        return e, e.unit, UNITS[e.unit][0]
    return None


def dimension(e: Expr, joint_dims=None):
    """The dimension of an expression (see above); raises DimensionProblem where two quantities of
    different dimensions are added or subtracted. ``joint_dims``: the dimension of each joint
    coordinate (ANGLE or LENGTH), when the robot is known."""
    from .units import DIMENSIONLESS, LENGTH
    if isinstance(e, Num):
        w = _written(e)
        return w[2] if w else None
    if isinstance(e, Sym):
        if e.name == "com":
            return LENGTH
        if e.name == "q" and joint_dims is not None:
            return tuple(joint_dims)
        return None
    if isinstance(e, Call):
        args = [dimension(a, joint_dims) if e.func not in ("position", "rotation") else None for a in e.args]
        if e.func == "position":
            return LENGTH
        if e.func == "rotation":
            return DIMENSIONLESS
        if e.func == "norm" and args:
            return _uniform(args[0])
        if e.func in ("sin", "cos"):
            return DIMENSIONLESS
        return None
    if isinstance(e, Index):
        d = dimension(e.base, joint_dims)
        if isinstance(d, tuple):
            return _elem(d, e.indices[0]) if len(e.indices) == 1 else None
        return d
    if isinstance(e, Neg):
        return dimension(e.arg, joint_dims)
    if isinstance(e, Vector):
        items = [dimension(it, joint_dims) for it in e.items]
        return tuple(None if isinstance(d, tuple) else d for d in items)
    if isinstance(e, BinOp):
        a, b = dimension(e.lhs, joint_dims), dimension(e.rhs, joint_dims)
        if e.op in "+-":
            hit = _clash(a, b)
            if hit is None:
                return b if a is None else a
            # a number written with a unit that does not fit: the unit is wrong
            index, da, db = hit
            verb = "added to" if e.op == "+" else "subtracted from"
            w = _written(e.rhs, index)
            if w is not None:
                raise DimensionProblem(w[0].loc, f"unit '{w[1]}' is {db.description}, but it is {verb} "
                                                 f"{_description(da)}", w[1])
            w = _written(e.lhs, index)
            if w is not None:
                raise DimensionProblem(w[0].loc, f"unit '{w[1]}' is {da.description}, but {_description(db)} "
                                                 f"is {verb} it", w[1])
            return None
        return _scale(a, b, divide=e.op == "/")
    return None


def dimension_problem(c: Constraint, joint_dims=None) -> DimensionProblem | None:
    """The first place in a constraint where a number written with a unit meets a quantity of another
    dimension (added, subtracted or compared), or None."""
    try:
        lhs = dimension(c.lhs, joint_dims)
        for bound in ((c.rhs,) if c.op != "in" else (c.lo, c.hi)):
            hit = _clash(lhs, dimension(bound, joint_dims))
            if hit is None:
                continue
            index, dl, db = hit
            w = _written(bound, index)
            if w is not None:
                return DimensionProblem(w[0].loc, f"unit '{w[1]}' is {db.description}, but the expression it "
                                                  f"bounds is {_description(dl)}", w[1])
            w = _written(c.lhs, index)
            if w is not None:
                return DimensionProblem(w[0].loc, f"unit '{w[1]}' is {dl.description}, but the expression it "
                                                  f"bounds is {_description(db)}", w[1])
    except DimensionProblem as problem:
        return problem
    return None
