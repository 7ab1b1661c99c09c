"""YAML front-end: ``*.stack.yaml`` and scenario files -> generic syntax tree.

PyYAML's composer keeps the start mark (line, column) of every node; we turn
the node graph into :mod:`lexstack.dsl.syntax` nodes carrying those positions.
Plain scalars such as ``58 mm`` become numbers with units, plain identifiers
become names, quoted scalars stay strings.
"""
from __future__ import annotations

import math
import re

import yaml

from .errors import Reporter, SourceLoc, SourceText
from .syntax import Syn, SynArg, SynBool, SynList, SynMap, SynName, SynNumber, SynString
from .errors import check_nesting, too_deep
from .limits import MAX_NESTING, MAX_YAML_NODES, line_column
from .units import UNITS
from .yaml_errors import syntax_error

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*[A-Za-z0-9_]|[A-Za-z_]")
_QUANTITY = re.compile(r"([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)(?:\s*(\S(?:.*\S)?))?")
_INT = re.compile(r"[+-]?\d+")


def _loc(source: SourceText, node: yaml.Node) -> SourceLoc:
    return SourceLoc(source.name, node.start_mark.line + 1, node.start_mark.column + 1)


def _scalar(source: SourceText, node: yaml.ScalarNode, rep: Reporter) -> Syn:
    loc = _loc(source, node)
    text = node.value
    if node.style in ("'", '"', "|", ">"):
        return SynString(loc, text, quoted=True)
    tag = node.tag
    if tag.endswith(":bool"):
        return SynBool(loc, text.lower() in ("true", "yes", "on", "y"))
    if tag.endswith(":null"):
        return SynString(loc, text, quoted=False) if text not in ("", "~", "null", "Null", "NULL") else \
            SynString(loc, "", quoted=False)
    m = _QUANTITY.fullmatch(text.strip())
    if m and (m.group(2) is None or m.group(2) in UNITS):
        return SynNumber(loc, float(m.group(1)), m.group(2), _INT.fullmatch(m.group(1)) is not None, m.group(1))
    if tag.endswith(":float") or tag.endswith(":int"):
        # YAML's other spellings of numbers (0x1f, 1_000, .inf): the value YAML gives them
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            value = None
        if isinstance(value, int) and not isinstance(value, bool):
            literal = str(value) if value.bit_length() < 1200 else text   # (a huge one: too large anyway)
            return SynNumber(loc, float(value) if value.bit_length() < 1000 else math.inf, None, True, literal)
        if isinstance(value, float):
            return SynNumber(loc, value, None, False, text)
    if _IDENT.fullmatch(text):
        return SynName(loc, text)
    return SynString(loc, text, quoted=False)


class _Budget:
    """Counts the nodes a document expands to (aliases expand into copies)."""

    __slots__ = ("left",)

    def __init__(self):
        self.left = MAX_YAML_NODES


class _Alias:
    """An alias (``*name``) in the composed graph: the node it refers to, and where it is written."""

    __slots__ = ("target", "mark")

    def __init__(self, target: yaml.Node, mark):
        self.target, self.mark = target, mark


class _TooDeep(Exception):
    def __init__(self, mark):
        super().__init__("too deep")
        self.mark = mark


class _Loader(yaml.SafeLoader):
    """PyYAML's safe composer, keeping where each alias is written (so that an alias bomb is reported
    at the alias whose copy crosses the bound) and refusing collections nested deeper than
    MAX_NESTING (block indentation included) before its recursion does."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            return _Alias(super().compose_node(parent, index), mark)
        if self.check_event(yaml.SequenceStartEvent, yaml.MappingStartEvent):
            self._depth += 1
            try:
                if self._depth > MAX_NESTING:
                    raise _TooDeep(self.peek_event().start_mark)
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1
        return super().compose_node(parent, index)


def _mark_loc(source: SourceText, mark) -> SourceLoc:
    return SourceLoc(source.name, mark.line + 1, mark.column + 1)


def _convert(source: SourceText, node, rep: Reporter, budget: _Budget | None = None, alias: _Alias | None = None,
             path: frozenset = frozenset()) -> Syn:
    """``alias``: the outermost alias being expanded (None outside any); ``path``: the collections
    being converted (an alias to one of them would expand forever)."""
    budget = budget if budget is not None else _Budget()
    if isinstance(node, _Alias):
        if id(node.target) in path:
            raise rep.fail(_mark_loc(source, node.mark), "this alias refers to a collection it is inside of",
                           hint="an alias *name copies the anchor &name: inside it, the copy would never end")
        return _convert(source, node.target, rep, budget, alias or node, path)
    budget.left -= 1
    if budget.left < 0:
        # at the alias (written in the document) whose copy crosses the bound, else at the node
        at = _mark_loc(source, alias.mark) if alias is not None else _loc(source, node)
        raise rep.fail(at, f"the document expands to more than {MAX_YAML_NODES:,} values",
                       hint="YAML aliases (*name) copy what they point to: a few lines of them can expand to "
                            "billions of values")
    if isinstance(node, yaml.ScalarNode):
        return _scalar(source, node, rep)
    inner = path | {id(node)}
    if isinstance(node, yaml.SequenceNode):
        return SynList(_loc(source, node), tuple(_convert(source, n, rep, budget, alias, inner) for n in node.value))
    if isinstance(node, yaml.MappingNode):
        entries = []
        seen: dict[str, SourceLoc] = {}
        for knode, vnode in node.value:
            if isinstance(knode, _Alias):
                knode = knode.target
            kloc = _loc(source, knode)
            if not isinstance(knode, yaml.ScalarNode):
                rep.error(kloc, "mapping keys must be plain words")
                continue
            key = knode.value
            if key in seen:
                rep.error(kloc, f"duplicate key '{key}' (first at line {seen[key].line})")
                continue
            seen[key] = kloc
            entries.append(SynArg(key, kloc, _convert(source, vnode, rep, budget, alias, inner)))
        return SynMap(_loc(source, node), tuple(entries))
    raise rep.fail(_loc(source, node), "unsupported YAML node")


def parse_yaml(source: SourceText) -> Syn | None:
    """Parse YAML text into a syntax tree (None for an empty document)."""
    rep = Reporter(source)
    check_nesting(source.text, source)
    try:
        node = yaml.compose(source.text, Loader=_Loader)
    except _TooDeep as exc:
        raise rep.fail(_mark_loc(source, exc.mark), f"collections nested deeper than {MAX_NESTING} levels",
                       hint="nothing in a spec needs that much nesting (YAML's indented blocks and "
                            "brackets count alike)") from None
    except RecursionError:
        raise too_deep(source) from None
    except yaml.MarkedYAMLError as exc:
        raise syntax_error(exc, source, rep) from None
    except yaml.reader.ReaderError as exc:
        # a character YAML does not allow (a NUL byte, a control character): at its place
        line, column = line_column(source.text, exc.position)
        code = exc.character if isinstance(exc.character, int) else ord(exc.character)
        name = {0: " (a NUL byte)", 0xFEFF: " (a byte-order mark)"}.get(code, "")
        raise rep.fail(SourceLoc(source.name, line, column),
                       f"YAML does not allow the character #x{code:04x}{name}",
                       hint="remove it: specs and scenarios are plain text") from None
    except yaml.YAMLError as exc:
        raise rep.fail(SourceLoc(source.name, 1, 1), f"YAML error: {exc}") from None
    if node is None:
        return None
    try:
        out = _convert(source, node, rep)
    except RecursionError:
        raise too_deep(source) from None
    rep.raise_if_any()
    return out
