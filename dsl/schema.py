"""Declarative parameter schema shared by both front-ends, the writer and the docs.

A spec node is a frozen dataclass whose fields carry a :class:`Param` in their
metadata (use :func:`param`). :func:`decode` turns a generic syntax node
(:mod:`lexstack.dsl.syntax`) into such a dataclass, checking kinds, units and
ranges and collecting every problem in a :class:`~lexstack.dsl.errors.Reporter`.
:func:`encode_fields` is the reverse used by the writer.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Sequence

from .errors import Reporter, SourceLoc, UNKNOWN_LOC
from .syntax import Syn, SynBool, SynCall, SynExpr, SynList, SynMap, SynName, SynNumber, SynString
from .units import DIMENSIONLESS, FRACTION, Dimension, UnitError, format_quantity, format_vector, to_si, units_of

MISSING = dataclasses.MISSING

#: the largest integer a spec may write (the largest a float holds exactly)
MAX_INTEGER = 2 ** 53


@dataclass(frozen=True)
class Param:
    """How one field of a spec node is written and checked.

    kind: quantity | int | bool | name | names | string | strings | choice | vec | vecs |
          constraint | nodes | named (every keyword argument that is not another parameter:
          ``name value`` pairs of quantities, e.g. joint values by joint name)
    """

    kind: str
    doc: str
    dim: Dimension = DIMENSIONLESS
    positional: bool = False
    choices: tuple[str, ...] = ()
    length: int | None = None          # vec: exact length; vecs: length of each vector
    minimum: float | None = None
    exclusive_minimum: bool = False
    maximum: float | None = None
    node_types: tuple[type, ...] = ()  # nodes: allowed item classes (selected by kind name)
    example: str | None = None
    #: what a name (or each of a list of names) refers to: on the robot ("link", "frame", "joint
    #: pattern"; checked against the robot model when the spec is resolved) or a declaration of the
    #: spec ("sensor", "contact", "uncertainty", "reference"; checked when the spec is read)
    refers: str | None = None
    #: for declarations: the kinds of node allowed (default any), and built-in names also accepted
    refers_kinds: tuple[str, ...] = ()
    builtins: tuple[str, ...] = ()
    #: choice: values recognised but not offered, each with (why, what to write instead)
    rejected: tuple[tuple[str, str, str], ...] = ()
    #: the control modes in which the parameter means something (empty: every mode); setting it in
    #: another mode is an error at its value, never an option that is read and ignored
    modes: tuple[str, ...] = ()


#: ``refers`` values checked against the robot model
ROBOT_REFERS = ("link", "frame", "joint pattern")
#: ``refers`` values checked against the spec's own declarations
SECTION_REFERS = ("sensor", "contact", "uncertainty", "reference")


def param(kind: str, doc: str, *, default: Any = MISSING, **kw) -> Any:
    """A dataclass field described by a :class:`Param`. Without ``default`` it is required."""
    meta = {"param": Param(kind, doc, **kw)}
    if default is MISSING:
        return field(metadata=meta, kw_only=True)
    return field(default=default, metadata=meta, kw_only=True)


def loc_field() -> Any:
    return field(default=UNKNOWN_LOC, compare=False, repr=False, kw_only=True)


def locs_field() -> Any:
    return field(default=(), compare=False, repr=False, kw_only=True)


@dataclass(frozen=True)
class Node:
    """Base of all spec nodes: where it starts, and where each of its fields was written."""

    loc: SourceLoc = loc_field()
    field_locs: tuple[tuple[str, SourceLoc], ...] = locs_field()

    #: the name of this node kind as written in files (``proximity_ring``); set on subclasses
    KIND: ClassVar[str] = ""

    def loc_of(self, name: str) -> SourceLoc:
        """Where field ``name`` (or ``name[i]`` for a list item) was written; the node's loc if unknown."""
        for key, loc in self.field_locs:
            if key == name:
                return loc
        base = name.split("[", 1)[0]
        for key, loc in self.field_locs:
            if key == base:
                return loc
        return self.loc

    def key_loc_of(self, name: str) -> SourceLoc:
        """Where parameter ``name`` itself was written (its key; an unnamed argument's value): errors
        about the parameter rather than its value go there. Falls back to :meth:`loc_of`."""
        for key, loc in self.field_locs:
            if key == name + "=":
                return loc
        return self.loc_of(name)


def params_of(cls: type) -> list[tuple[dataclasses.Field, Param]]:
    """The parameters of a node class: positional ones first, then the class's own, then those
    inherited from the nearest base, and so on up to the root."""

    def depth(name: str) -> int:
        for i, klass in enumerate(cls.__mro__):
            if name in klass.__dict__.get("__annotations__", {}):
                return i
        return len(cls.__mro__)

    out = []
    for f in dataclasses.fields(cls):
        p = f.metadata.get("param")
        if p is not None:
            out.append((f, p))
    out.sort(key=lambda fp: (not fp[1].positional, depth(fp[0].name)))
    return out


def field_default(f: dataclasses.Field) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return MISSING


# ----------------------------------------------------------------------------------------
# decoding
# ----------------------------------------------------------------------------------------

class _Bad(Exception):
    """Internal: a value could not be decoded (the problem is already reported)."""


def _kind_word(p: Param) -> str:
    if p.kind == "quantity":
        if p.dim is DIMENSIONLESS:
            return "a number"
        units = units_of(p.dim)
        return f"{p.dim.description} such as {p.example or '1 ' + units[0]}"
    return {
        "int": "an integer",
        "bool": "true or false",
        "name": "a name",
        "names": "a name or a list of names",
        "string": "a string",
        "strings": "a string or a list of strings",
        "choice": "one of " + ", ".join(p.choices),
        "vec": f"a list of {p.length or 'some'} numbers"
               + (f" ({p.dim.description})" if p.dim is not DIMENSIONLESS else ""),
        "vecs": f"a list of {p.length or ''}-vectors".replace(" -", " "),
        "constraint": "an expression constraint such as 'com[2] >= 0.7 m'",
        "nodes": "a list of " + " or ".join(t.KIND for t in p.node_types),
        "named": f"name value pairs ({p.dim.description})" if p.dim is not DIMENSIONLESS else "name value pairs",
    }.get(p.kind, p.kind)


class Decoder:
    """Decodes syntax nodes into spec nodes, reporting into ``rep``."""

    def __init__(self, rep: Reporter, parse_constraint: Callable[[str, SourceLoc], Any] | None = None,
                 parse_list: Callable[[str, SourceLoc], Any] | None = None):
        self.rep = rep
        self.parse_constraint = parse_constraint
        self.parse_list = parse_list

    def embedded(self, s: Syn, parse: Callable[[str, SourceLoc], Any] | None) -> Any:
        """Parse the text of a quoted YAML string (a list with a unit, an expression) in place."""
        from .errors import SpecError
        quoted = getattr(s, "quoted", False)
        loc = SourceLoc(s.loc.file, s.loc.line, s.loc.column + 1) if quoted else s.loc
        try:
            return parse(s.value, loc)
        except SpecError as exc:
            self.rep.diagnostics.extend(exc.diagnostics)
            raise _Bad from None

    def _as_list(self, s: Syn) -> Syn:
        """A quoted string like "[0, -90, 0] deg" (YAML cannot attach a unit to a list) as a list.
        The list is placed at the string (its opening quote), like every other quoted value."""
        if isinstance(s, SynString) and self.parse_list is not None and s.value.lstrip().startswith("["):
            return dataclasses.replace(self.embedded(s, self.parse_list), loc=s.loc)
        return s

    # -- scalars --------------------------------------------------------------------------
    def number(self, syn: Syn, p: Param, unit_from_list: str | None, what: str,
               unit_loc: SourceLoc | None = None) -> float:
        """``unit_from_list``: the unit written after the list this number is in (errors about it are
        reported at ``unit_loc``, where it is written)."""
        # a quoted quantity ('10 ms') is how YAML users quote: read it like the plain one
        if isinstance(syn, SynString):
            parsed = _quoted_number(syn)
            if parsed is not None:
                syn = parsed
        if not isinstance(syn, SynNumber):
            if isinstance(syn, SynString) and _looks_like_quantity(syn.value):
                num, unit = syn.value.split(None, 1)
                self.rep.error(syn.loc, f"unknown unit '{unit}' in {what}", expected=_kind_word(p),
                               choices=units_of(p.dim) if p.dim is not DIMENSIONLESS else (), near=unit)
                raise _Bad
            self.rep.error(syn.loc, f"{what} must be {_kind_word(p)}, got {syn.describe()}")
            raise _Bad
        unit = syn.unit if syn.unit is not None else unit_from_list
        try:
            value = to_si(syn.value, unit, p.dim)
        except UnitError as exc:
            at = syn.loc if syn.unit is not None or unit_loc is None else unit_loc
            self.rep.error(at, f"{exc} (in {what})", expected=exc.expected, choices=exc.choices, near=unit,
                           hint=exc.hint)
            raise _Bad from None
        if not math.isfinite(value):
            self.rep.error(syn.loc, f"{what} must be finite")
            raise _Bad
        # ranges name the value as written: '100 %', not its SI fraction 1
        shown = syn.number_text() + (f" {unit}" if unit else "")
        self._range(syn.loc, value, p, what, shown)
        if p.dim is FRACTION and unit is None and value > 1.0:
            self.rep.warn(syn.loc, f"{what} is the bare number {syn.value:g}, which means {100 * value:g} %",
                          hint=f"a fraction is a bare number from 0 to 1 or a percentage: "
                               f"write '{syn.value:g} %' if you meant percent")
        return value

    def _range(self, loc: SourceLoc, value: float, p: Param, what: str, shown: str | None = None) -> None:
        """``shown``: the value as the user wrote it (default: the value in the dimension's best unit)."""
        got = shown if shown is not None else format_quantity(value, p.dim)
        if p.minimum is not None:
            if value < p.minimum or (p.exclusive_minimum and value <= p.minimum):
                rel = ">" if p.exclusive_minimum else "≥"
                self.rep.error(loc, f"{what} must be {rel} {format_quantity(p.minimum, p.dim)}, got {got}")
                raise _Bad
        if p.maximum is not None and value > p.maximum:
            self.rep.error(loc, f"{what} must be ≤ {format_quantity(p.maximum, p.dim)}, got {got}")
            raise _Bad

    def integer(self, syn: Syn, p: Param, what: str) -> int:
        if isinstance(syn, SynString):
            parsed = _quoted_number(syn)
            if parsed is not None:
                syn = parsed
        if not isinstance(syn, SynNumber) or not syn.is_int or syn.unit is not None:
            self.rep.error(syn.loc, f"{what} must be an integer, got {syn.describe()}")
            raise _Bad
        # exact: an integer literal is never rounded through a float (2**53 + 1 is not 2**53)
        value = syn.exact
        if value is None or abs(value) > MAX_INTEGER:
            self.rep.error(syn.loc, f"{what} is too large for an integer here: {syn.number_text()}",
                           expected=_kind_word(p) + (f" up to {p.maximum:g}" if p.maximum is not None
                                                     else " of at most 2**53"))
            raise _Bad
        self._range(syn.loc, value, p, what, syn.number_text())
        return value

    def boolean(self, syn: Syn, what: str) -> bool:
        if isinstance(syn, SynBool):
            return syn.value
        self.rep.error(syn.loc, f"{what} must be true or false, got {syn.describe()}")
        raise _Bad

    def name(self, syn: Syn, p: Param, what: str) -> str:
        if isinstance(syn, SynName):
            return syn.value
        # a quoted identifier is a name too: YAML users quote words YAML would read otherwise (no, on, null)
        if isinstance(syn, SynString) and _is_identifier(syn.value):
            return syn.value
        self.rep.error(syn.loc, f"{what} must be a name, got {syn.describe()}")
        raise _Bad

    def string(self, syn: Syn, what: str) -> str:
        if isinstance(syn, (SynString, SynName)):
            return syn.value
        self.rep.error(syn.loc, f"{what} must be a string, got {syn.describe()}")
        raise _Bad

    def choice(self, syn: Syn, p: Param, what: str) -> str:
        if isinstance(syn, (SynName, SynString)):
            if syn.value in p.choices:
                return syn.value
            for value, why, instead in p.rejected:
                if syn.value == value:
                    self.rep.error(syn.loc, f"{what} '{value}' is not available: {why}", hint=instead,
                                   choices=p.choices)
                    raise _Bad
            self.rep.error(syn.loc, f"unknown {what} '{syn.value}'", expected=_kind_word(p),
                           choices=p.choices, near=syn.value)
            raise _Bad
        self.rep.error(syn.loc, f"{what} must be one of {', '.join(p.choices)}, got {syn.describe()}")
        raise _Bad

    def listed(self, syn: Syn) -> tuple[Syn, ...]:
        if isinstance(syn, SynList):
            return syn.items
        return (syn,)

    def list_unit(self, syn: SynList, p: Param, what: str) -> None:
        """The unit written after a list, checked once, where it is written."""
        if syn.unit is None:
            return
        try:
            to_si(1.0, syn.unit, p.dim)
        except UnitError as exc:
            self.rep.error(syn.unit_loc or syn.loc, f"{exc} (in {what})", expected=exc.expected,
                           choices=exc.choices, near=syn.unit, hint=exc.hint)
            raise _Bad from None

    def vector(self, syn: Syn, p: Param, what: str, outer_unit: str | None = None,
               length: int | None = None, outer_unit_loc: SourceLoc | None = None) -> tuple[float, ...]:
        """A list of numbers; ``p``'s minimum and maximum bound each of them."""
        syn = self._as_list(syn)
        if not isinstance(syn, SynList):
            self.rep.error(syn.loc, f"{what} must be {_kind_word(p)}, got {syn.describe()}")
            raise _Bad
        self.list_unit(syn, p, what)
        unit = syn.unit or outer_unit
        unit_loc = syn.unit_loc if syn.unit else outer_unit_loc
        n = length if length is not None else p.length
        if n is not None and len(syn.items) != n:
            self.rep.error(syn.loc, f"{what} must have {n} components, got {len(syn.items)}")
            raise _Bad
        scalar = dataclasses.replace(p, kind="quantity")
        return tuple(self.number(item, scalar, unit, f"{what}[{i}]", unit_loc) for i, item in enumerate(syn.items))

    # -- nodes ----------------------------------------------------------------------------
    def node(self, cls: type, syn: Syn, what: str, extra: dict | None = None) -> Any:
        """Decode ``syn`` (a call, mapping or argument list) into dataclass ``cls``."""
        if isinstance(syn, SynCall):
            positional, keywords = list(syn.positional), list(syn.keywords)
        elif isinstance(syn, SynMap):
            positional, keywords = [], list(syn.entries)
        elif isinstance(syn, SynList) or isinstance(syn, (SynName, SynString, SynNumber, SynBool, SynExpr)):
            positional, keywords = [syn], []
        else:
            self.rep.error(syn.loc, f"{what} must be {cls.KIND}(...)")
            raise _Bad
        plist = params_of(cls)
        by_name = {f.name: (f, p) for f, p in plist}
        pos_params = [(f, p) for f, p in plist if p.positional]
        spread = next(((f, p) for f, p in plist if p.kind == "named"), None)
        named: list[tuple[str, float]] = []
        values: dict[str, Any] = dict(extra or {})
        locs: list[tuple[str, SourceLoc]] = []
        ok = True
        if len(positional) > len(pos_params):
            extra_syn = positional[len(pos_params)]
            if pos_params:
                expected = (f"at most {len(pos_params)} unnamed argument(s) "
                            f"({', '.join(f.name for f, _ in pos_params)}); name the others")
            else:
                expected = "named arguments: key value"
            self.rep.error(extra_syn.loc, f"unexpected unnamed argument in {what}", expected=expected,
                           choices=tuple(f.name for f, _ in plist))
            ok = False
        assigned: dict[str, tuple[Syn, SourceLoc]] = {}
        for (f, _), s in zip(pos_params, positional):
            assigned[f.name] = (s, s.loc)
        for arg in keywords:
            if arg.key not in by_name and spread is not None:
                # a `name value` pair for the class's named field (joint values by joint name)
                if any(k == arg.key for k, _ in named):
                    self.rep.error(arg.key_loc, f"'{arg.key}' given twice in {what}")
                    ok = False
                    continue
                locs.append((f"{spread[0].name}[{len(named)}]", arg.key_loc))
                try:
                    scalar = dataclasses.replace(spread[1], kind="quantity")
                    named.append((arg.key, self.number(arg.value, scalar, None, f"'{arg.key}'")))
                except _Bad:
                    ok = False
                continue
            if arg.key not in by_name:
                self.rep.error(arg.key_loc, f"unknown parameter '{arg.key}' for {cls.KIND or what}",
                               expected="one of the parameters of " + (cls.KIND or what),
                               choices=tuple(f.name for f, _ in plist), near=arg.key)
                ok = False
                continue
            if arg.key in assigned:
                self.rep.error(arg.key_loc, f"parameter '{arg.key}' given twice in {what}")
                ok = False
                continue
            assigned[arg.key] = (arg.value, arg.key_loc)
        if spread is not None and named:
            values[spread[0].name] = tuple(named)
        for f, p in plist:
            if f.name in values:
                continue
            if f.name not in assigned:
                if field_default(f) is MISSING:
                    self.rep.error(syn.loc, f"missing required parameter '{f.name}' in {what}",
                                   expected=f"{f.name}: {_kind_word(p)}" + (f" ({p.doc})" if p.doc else ""))
                    ok = False
                continue
            s, key_loc = assigned[f.name]
            locs.append((f.name, s.loc))
            locs.append((f.name + "=", key_loc))
            try:
                values[f.name] = self.value(s, p, f"'{f.name}'", locs, f.name)
            except _Bad:
                ok = False
        if not ok:
            raise _Bad
        return cls(loc=syn.loc, field_locs=tuple(locs), **values)

    def value(self, s: Syn, p: Param, what: str, locs: list, key: str) -> Any:
        k = p.kind
        if k == "quantity":
            return self.number(s, p, None, what)
        if k == "int":
            return self.integer(s, p, what)
        if k == "bool":
            return self.boolean(s, what)
        if k == "name":
            return self.name(s, p, what)
        if k == "string":
            return self.string(s, what)
        if k == "choice":
            return self.choice(s, p, what)
        if k in ("names", "strings"):
            items = self.listed(s)
            out = []
            bad = False
            for i, item in enumerate(items):
                locs.append((f"{key}[{i}]", item.loc))
                try:
                    out.append(self.name(item, p, what) if k == "names" else self.string(item, what))
                except _Bad:
                    bad = True
            if bad:
                raise _Bad
            if not out:
                self.rep.error(s.loc, f"{what} must not be empty")
                raise _Bad
            return tuple(out)
        if k == "vec":
            return self.vector(s, p, what)
        if k == "vecs":
            s = self._as_list(s)
            if not isinstance(s, SynList) or not s.items:
                self.rep.error(s.loc, f"{what} must be a non-empty list of vectors, got {s.describe()}")
                raise _Bad
            self.list_unit(s, p, what)
            out = []
            bad = False
            for i, item in enumerate(s.items):
                try:
                    out.append(self.vector(item, p, f"{what}[{i}]", outer_unit=s.unit, outer_unit_loc=s.unit_loc))
                except _Bad:
                    bad = True
            if bad:
                raise _Bad
            return tuple(out)
        if k == "constraint":
            if isinstance(s, SynExpr):
                return s.tree
            if isinstance(s, (SynString, SynName)) and self.parse_constraint is not None:
                return self.embedded(s, self.parse_constraint)
            self.rep.error(s.loc, f"{what} must be {_kind_word(p)}, got {s.describe()}")
            raise _Bad
        if k == "nodes":
            if isinstance(s, SynMap):
                # one YAML mapping is not silently a one-item list: it is usually a list whose '- ' was lost
                self.rep.error(s.loc, f"{what} must be a list of {' or '.join(t.KIND for t in p.node_types)}, "
                                      "got one mapping",
                               hint="for a single item write a one-item YAML list: '- ' before it, or [{...}]")
                raise _Bad
            items = self.listed(s)
            kinds = {t.KIND: t for t in p.node_types}
            out = []
            bad = False
            for i, item in enumerate(items):
                try:
                    if isinstance(item, SynCall):
                        cls = kinds.get(item.kind)
                        if cls is None:
                            self.rep.error(item.loc, f"unknown item '{item.kind}' in {what}",
                                           choices=tuple(kinds), near=item.kind)
                            raise _Bad
                        if item.mapping and len(p.node_types) == 1 and item.kind not in kinds:
                            raise _Bad
                        out.append(self.node(cls, item, f"{what}[{i}]"))
                    elif isinstance(item, SynMap) and len(p.node_types) == 1:
                        out.append(self.node(p.node_types[0], item, f"{what}[{i}]"))
                    else:
                        kinds = " or ".join(f"{t.KIND}(...)" for t in p.node_types)
                        self.rep.error(item.loc, f"{what}[{i}] must be {kinds}, got {item.describe()}")
                        raise _Bad
                except _Bad:
                    bad = True
            if bad:
                raise _Bad
            return tuple(out)
        raise ValueError(f"unknown param kind {k!r}")


def _is_identifier(text: str) -> bool:
    import re
    return re.fullmatch(r"[A-Za-z_][A-Za-z0-9_.\-]*[A-Za-z0-9_]|[A-Za-z_]", text) is not None


_PLAIN_Q = None


def _parse_plain_quantity(text: str) -> tuple[float, str | None, bool, str] | None:
    """Parse a YAML plain scalar like ``58 mm``, ``-0.1 /s``, ``10 %`` (None if it is not one):
    (value, unit, is an integer, the number as written)."""
    import re
    global _PLAIN_Q
    if _PLAIN_Q is None:
        _PLAIN_Q = re.compile(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(\S.*?)?\s*$")
    m = _PLAIN_Q.fullmatch(text)
    if not m:
        return None
    num, unit = m.group(1), m.group(2)
    from .units import UNITS
    if unit is not None and unit not in UNITS:
        return None
    is_int = re.fullmatch(r"[+-]?\d+", num) is not None
    return float(num), unit, is_int, num


def _quoted_number(syn: SynString) -> SynNumber | None:
    """A quoted quantity ('10 ms') as the number it would be unquoted (placed at the string)."""
    parsed = _parse_plain_quantity(syn.value)
    if parsed is None:
        return None
    value, unit, is_int, literal = parsed
    return SynNumber(syn.loc, value, unit, is_int, literal)


def _looks_like_quantity(text: str) -> bool:
    import re
    return re.fullmatch(r"\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\s+\S+.*", text) is not None


def decode(cls: type, syn: Syn, rep: Reporter, what: str, *, extra: dict | None = None) -> Any | None:
    """Decode one node; returns None (with problems in ``rep``) when it is invalid."""
    try:
        return make_decoder(rep).node(cls, syn, what, extra)
    except _Bad:
        return None


def make_decoder(rep: Reporter) -> Decoder:
    """A decoder that parses embedded text (YAML strings) with the text grammar."""
    from .text_frontend import parse_constraint_text, parse_list_text

    return Decoder(rep, lambda text, loc: parse_constraint_text(text, loc, rep.sources.get(loc.file)),
                   lambda text, loc: parse_list_text(text, loc, rep.sources.get(loc.file)))


# ----------------------------------------------------------------------------------------
# encoding (used by the writer)
# ----------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Encoded:
    """A field ready to be written: ``text`` for the text form, ``yaml`` for the YAML form."""

    name: str
    text: str
    yaml: Any
    positional: bool
    #: the field is written as its own ``name value`` pairs (kind ``named``), not under its name
    spread: bool = False


def encode_fields(node: Node, skip: Sequence[str] = ()) -> list[Encoded]:
    """The non-default fields of ``node`` in declaration order."""
    out = []
    for f, p in params_of(type(node)):
        if f.name in skip:
            continue
        v = getattr(node, f.name)
        d = field_default(f)
        if d is not MISSING and v == d:
            continue
        out.append(Encoded(f.name, *_encode_value(v, p), p.positional, p.kind == "named"))
    return out


def _encode_value(v: Any, p: Param) -> tuple[str, Any]:
    from .expr import format_constraint
    k = p.kind
    if k == "quantity":
        t = format_quantity(v, p.dim)
        return t, (t if " " in t else _yaml_num(v))
    if k == "int":
        return str(v), v
    if k == "bool":
        return ("true" if v else "false"), bool(v)
    if k in ("name", "choice"):
        return v, v
    if k == "string":
        return _quote(v), QuotedStr(v)
    if k == "names":
        return ("[" + ", ".join(v) + "]" if len(v) != 1 else v[0]), list(v)
    if k == "strings":
        return "[" + ", ".join(_quote(s) for s in v) + "]", [QuotedStr(s) for s in v]
    if k == "vec":
        texts, unit = format_vector(v, p.dim)
        body = "[" + ", ".join(texts) + "]"
        text = body + (f" {unit}" if unit else "")
        if unit is None or unit == p.dim.si_unit:
            return text, [_yaml_num(x) for x in v]
        return text, QuotedStr(text)
    if k == "vecs":
        flat = [x for vec in v for x in vec]
        texts, unit = format_vector(flat, p.dim)
        it = iter(texts)
        rows = ["[" + ", ".join(next(it) for _ in vec) + "]" for vec in v]
        text = "[" + ", ".join(rows) + "]" + (f" {unit}" if unit else "")
        if unit is None or unit == p.dim.si_unit:
            return text, [[_yaml_num(x) for x in vec] for vec in v]
        return text, QuotedStr(text)
    if k == "constraint":
        t = format_constraint(v)
        return t, QuotedStr(t)
    if k == "named":
        items = [(name, format_quantity(x, p.dim)) for name, x in v]
        return ", ".join(f"{name} {t}" for name, t in items), {name: (t if " " in t else _yaml_num(x))
                                                               for (name, t), (_, x) in zip(items, v)}
    if k == "nodes":
        single = len(p.node_types) == 1
        return "[" + ", ".join(node_text(n) for n in v) + "]", [node_yaml(n, single_kind=single) for n in v]
    raise ValueError(k)


class QuotedStr(str):
    """A string the YAML writer always quotes (paths, patterns, expressions)."""


def _yaml_num(x: float):
    return int(x) if float(x).is_integer() and abs(x) < 1e15 else float(x)


def _quote(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t") + '"'


def node_text(node, kind: str | None = None, skip=("name",)) -> str:
    """``kind(positional, key value, ...)`` for one node."""
    fields = encode_fields(node, skip=skip)
    parts = []
    for f in fields:
        parts.append(f.text if f.positional or f.spread else f"{f.name} {f.text}")
    return f"{kind or node.KIND}(" + ", ".join(parts) + ")"


def node_yaml(node, single_kind: bool = False, skip=("name",)):
    """``{kind: {key: value}}`` (or the bare mapping when the kind is implied)."""
    body = {}
    for f in encode_fields(node, skip=skip):
        if f.spread:
            body.update(f.yaml)
        else:
            body[f.name] = f.yaml
    return body if single_kind else {node.KIND: body}
