"""Text front-end: ``*.stack`` files -> generic syntax tree (:mod:`lexstack.dsl.syntax`).

The grammar lives in ``stack.lark`` and is loaded once. Parse errors become
:class:`SpecError` with the position, the offending line and what the parser
would have accepted there, in words.
"""
from __future__ import annotations

import re
from functools import lru_cache
from importlib import resources

import lark
from lark import Lark, Token, Transformer, v_args

from . import expr as ex
from .errors import Reporter, SourceLoc, SourceText, SpecError
from .errors import check_nesting, too_deep
from .syntax import RESERVED_WORDS, SynArg, SynBool, SynCall, SynExpr, SynList, SynName, SynNumber, SynString

#: how terminals read in "expected ..." messages
_TERMINAL_WORDS = {
    "NAME": "a name",
    "NUMBER": "a number",
    "INT": "an integer",
    "UNIT": "a unit",
    "STRING": 'a "string"',
    "LPAR": "'('",
    "RPAR": "')'",
    "LSQB": "'['",
    "RSQB": "']'",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "COMMA": "','",
    "EQUAL": "'='",
    "MINUS": "'-'",
    "PLUS": "'+'",
    "STAR": "'*'",
    "SLASH": "'/'",
    "CMP": "'==', '<=' or '>='",
    "_IN": "'in'",
    "HARD": "'hard'",
    "TRUE": "true",
    "FALSE": "false",
    "EXPR": "'expr'",
    "_NL": "end of line",
    "$END": "end of file",
    "_ROBOT": "'robot'",
    "_CONTROL": "'control'",
    "_SENSOR": "'sensor'",
    "_CONTACT": "'contact'",
    "_UNCERTAINTY": "'uncertainty'",
    "_REFERENCE": "'reference'",
    "_LEVEL": "'level'",
    "LESSTHAN": "'<'",
    "MORETHAN": "'>'",
}

STATEMENT_KEYWORDS = ("robot", "control", "sensor", "contact", "uncertainty", "reference", "level")


class _DropNewlinesInBrackets:
    """Post-lexer: newlines inside (...) and [...] do not end a statement.

    ``open`` keeps (line, bracket, column) of the brackets still open, for error hints.
    """

    always_accept = ("_NL",)

    def __init__(self):
        self.open: list[tuple[int, str, int]] = []
        #: level blocks' braces still open (newlines inside them stay significant)
        self.braces: list[tuple[int, str, int]] = []

    def unclosed(self) -> list[tuple[int, str, int]]:
        """(line, bracket, column) of every bracket still open, innermost last."""
        return sorted(self.braces + self.open, key=lambda b: (b[0], b[2]))

    def process(self, stream):
        self.open = []
        self.braces = []
        for tok in stream:
            if tok.type == "LBRACE":
                self.braces.append((tok.line, str(tok), tok.column))
            elif tok.type == "RBRACE" and self.braces:
                self.braces.pop()
            if tok.type in ("LPAR", "LSQB"):
                self.open.append((tok.line, str(tok), tok.column))
            elif tok.type in ("RPAR", "RSQB"):
                if self.open:
                    self.open.pop()
            elif tok.type == "_NL" and self.open:
                continue
            yield tok


@lru_cache(maxsize=None)
def _parser(start: str) -> Lark:
    # maybe_placeholders: an omitted optional item ([...]) becomes None, so children keep their positions
    return Lark(_grammar(), parser="lalr", start=start, postlex=_DropNewlinesInBrackets(),
                propagate_positions=True, maybe_placeholders=True)


@lru_cache(maxsize=None)
def _embedded_parser(start: str) -> Lark:
    """Parser for text embedded in a YAML string: a constraint, or a list with a unit."""
    return Lark(_grammar(), parser="lalr", start=start, propagate_positions=True, maybe_placeholders=True)


@lru_cache(maxsize=None)
def _grammar() -> str:
    """The text of ``stack.lark``, shipped inside the package."""
    return resources.files("lexstack.dsl").joinpath("stack.lark").read_text(encoding="utf-8")


def _unescape(s: str) -> str:
    body = s[1:-1]
    out, i = [], 0
    while i < len(body):
        c = body[i]
        if c == "\\" and i + 1 < len(body):
            nxt = body[i + 1]
            out.append({"n": "\n", "t": "\t", '"': '"', "\\": "\\"}.get(nxt, nxt))
            i += 2
        else:
            out.append(c)
            i += 1
    return "".join(out)


def _number(tok: Token) -> tuple[float, bool]:
    text = str(tok)
    is_int = text.isdigit()
    return float(text), is_int


def _syn_number(loc: SourceLoc, tok: Token, unit, negative: bool = False) -> SynNumber:
    """A number literal, keeping its text (integers stay exact; messages quote what was written)."""
    value, is_int = _number(tok)
    text = ("-" if negative else "") + str(tok)
    return SynNumber(loc, -value if negative else value, str(unit) if unit is not None else None, is_int, text)


class _ToSyntax(Transformer):
    """Lark tree -> Syn nodes. ``line_offset``/``col_offset`` place an embedded text in its file."""

    def __init__(self, file: str, line_offset: int = 0, col_offset: int = 0):
        super().__init__()
        self.file = file
        self.line_offset = line_offset
        self.col_offset = col_offset

    def _loc(self, item) -> SourceLoc:
        line = getattr(item, "line", None)
        col = getattr(item, "column", None)
        if line is None:  # Tree
            meta = item.meta
            line, col = (meta.line, meta.column) if not meta.empty else (1, 1)
        if line == 1:
            col = col + self.col_offset
        return SourceLoc(self.file, line + self.line_offset, col)

    # ---- statements -------------------------------------------------------
    @v_args(tree=True)
    def start(self, tree):
        return list(tree.children)

    @v_args(tree=True)
    def robot_stmt(self, tree):
        return ("robot", self._loc(tree), tree.children[0])

    @v_args(tree=True)
    def control_stmt(self, tree):
        return ("control", self._loc(tree), tree.children[0])

    def _named(self, kind, tree):
        name_tok, value = tree.children
        return (kind, self._loc(tree), (str(name_tok), self._loc(name_tok), value))

    @v_args(tree=True)
    def sensor_stmt(self, tree):
        return self._named("sensor", tree)

    @v_args(tree=True)
    def contact_stmt(self, tree):
        return self._named("contact", tree)

    @v_args(tree=True)
    def uncertainty_stmt(self, tree):
        return self._named("uncertainty", tree)

    @v_args(tree=True)
    def reference_stmt(self, tree):
        return self._named("reference", tree)

    @v_args(tree=True)
    def level_single(self, tree):
        hard, task = tree.children
        return ("level", self._loc(tree), {"hard": hard is not None, "name": None, "tasks": [task]})

    @v_args(tree=True)
    def level_block(self, tree):
        hard, name, *tasks = tree.children
        return ("level", self._loc(tree), {"hard": hard is not None,
                                            "name": (str(name), self._loc(name)) if name is not None else None,
                                            "tasks": tasks})

    @v_args(tree=True)
    def named_task(self, tree):
        name_tok, call = tree.children
        return {"name": (str(name_tok), self._loc(name_tok)), "call": call, "loc": self._loc(tree)}

    @v_args(tree=True)
    def anonymous_task(self, tree):
        (call,) = tree.children
        return {"name": None, "call": call, "loc": self._loc(tree)}

    # ---- generic values ---------------------------------------------------
    @v_args(tree=True)
    def args(self, tree):
        return list(tree.children)

    @v_args(tree=True)
    def positional(self, tree):
        return tree.children[0]

    @v_args(tree=True)
    def keyword(self, tree):
        key, value = tree.children
        return SynArg(str(key), self._loc(key), value)

    @v_args(tree=True)
    def name(self, tree):
        tok = tree.children[0]
        return SynName(self._loc(tok), str(tok))

    @v_args(tree=True)
    def string(self, tree):
        tok = tree.children[0]
        return SynString(self._loc(tok), _unescape(str(tok)))

    @v_args(tree=True)
    def true(self, tree):
        return SynBool(self._loc(tree.children[0]), True)

    @v_args(tree=True)
    def false(self, tree):
        return SynBool(self._loc(tree.children[0]), False)

    @v_args(tree=True)
    def quantity(self, tree):
        num, unit = tree.children
        return _syn_number(self._loc(num), num, unit)

    @v_args(tree=True)
    def neg_quantity(self, tree):
        num, unit = tree.children
        return _syn_number(self._loc(tree), num, unit, negative=True)

    @v_args(tree=True)
    def list(self, tree):
        *items, unit = tree.children
        items = [i for i in items if i is not None]
        return SynList(self._loc(tree), tuple(items), str(unit) if unit is not None else None,
                       self._loc(unit) if unit is not None else None)

    @v_args(tree=True)
    def call(self, tree):
        name_tok, args = tree.children
        positional, keywords = [], []
        for a in args or []:
            (keywords if isinstance(a, SynArg) else positional).append(a)
        return SynCall(self._loc(name_tok), str(name_tok), tuple(positional), tuple(keywords))

    @v_args(tree=True)
    def expr_call(self, tree):
        kw_tok, constraint, *rest = tree.children
        keywords = []
        for i in range(0, len(rest), 2):
            keywords.append(SynArg(str(rest[i]), self._loc(rest[i]), rest[i + 1]))
        pos = SynExpr(constraint.loc, constraint)
        return SynCall(self._loc(kw_tok), "expr", (pos,), tuple(keywords))

    # ---- expressions -------------------------------------------------------
    @v_args(tree=True)
    def compare(self, tree):
        lhs, op, rhs = tree.children
        return self._checked(ex.Constraint(str(op), lhs, rhs, loc=self._loc(tree)))

    @v_args(tree=True)
    def within(self, tree):
        lhs, interval = tree.children
        lo, hi = interval
        return self._checked(ex.Constraint("in", lhs, None, lo, hi, loc=self._loc(tree)))

    @staticmethod
    def _checked(c: ex.Constraint) -> ex.Constraint:
        """Quantities of different dimensions added or compared are an error (joint coordinates are
        checked once the robot is known)."""
        problem = ex.dimension_problem(c)
        if problem is not None:
            raise _ExprUnitError(problem.loc, problem.unit or "", problem.message)
        return c

    @v_args(tree=True)
    def interval(self, tree):
        return tuple(tree.children)

    def _bin(self, op, tree):
        lhs, rhs = tree.children
        return ex.BinOp(op, lhs, rhs, loc=self._loc(tree))

    @v_args(tree=True)
    def add(self, tree):
        return self._bin("+", tree)

    @v_args(tree=True)
    def sub(self, tree):
        return self._bin("-", tree)

    @v_args(tree=True)
    def mul(self, tree):
        return self._bin("*", tree)

    @v_args(tree=True)
    def div(self, tree):
        return self._bin("/", tree)

    @v_args(tree=True)
    def negate(self, tree):
        (arg,) = tree.children
        if isinstance(arg, ex.Num):
            return ex.Num(-arg.value, loc=self._loc(tree), unit=arg.unit)
        return ex.Neg(arg, loc=self._loc(tree))

    @v_args(tree=True)
    def index(self, tree):
        base, *idx = tree.children
        return ex.Index(base, tuple(int(i) for i in idx), loc=self._loc(tree),
                        index_locs=tuple(self._loc(i) for i in idx))

    @v_args(tree=True)
    def e_number(self, tree):
        num, unit = tree.children
        value, _ = _number(num)
        loc = self._loc(num)
        if unit is not None:
            from .units import UNITS
            entry = UNITS.get(str(unit))
            if entry is None:
                # at the quantity's number, like every other unit error
                raise _ExprUnitError(loc, str(unit))
            value = value * entry[1]
        return ex.Num(value, loc=loc, unit=str(unit) if unit is not None else None)

    @v_args(tree=True)
    def e_name(self, tree):
        tok = tree.children[0]
        return ex.Sym(str(tok), loc=self._loc(tok))

    @v_args(tree=True)
    def e_call(self, tree):
        name_tok, *args = tree.children
        args = [a for a in args if a is not None]
        return ex.Call(str(name_tok), tuple(args), loc=self._loc(name_tok))

    @v_args(tree=True)
    def e_vector(self, tree):
        return ex.Vector(tuple(tree.children), loc=self._loc(tree))


class _ExprUnitError(Exception):
    """An unknown unit in an expression (``message`` None), or one of the wrong dimension."""

    def __init__(self, loc: SourceLoc, unit: str, message: str | None = None):
        super().__init__(unit)
        self.loc = loc
        self.unit = unit
        self.message = message


def _expected_words(expected) -> list[str]:
    words = []
    for t in sorted(expected):
        w = _TERMINAL_WORDS.get(t)
        if w is None:
            if t.startswith("__ANON") or t.startswith("_"):
                continue
            w = t.lower()
        if w not in words:
            words.append(w)
    return words


_CLOSERS = {"(": ")", "[": "]", "{": "}"}
_RUN = re.compile(r"[0-9A-Za-z_.%/^*]")
_NUMBER_RE = re.compile(r"(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?")
_WORD_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*[A-Za-z0-9_]|[A-Za-z_]")


def _code(line: str) -> str:
    """A line without its comment (a '#' outside a "string")."""
    quoted, i = False, 0
    while i < len(line):
        c = line[i]
        if quoted:
            if c == "\\":
                i += 2
                continue
            quoted = c != '"'
        elif c == '"':
            quoted = True
        elif c == "#":
            return line[:i]
        i += 1
    return line


def _end_before(lines: list[str], line: int, col: int) -> tuple[int, int]:
    """(line, column), 1-based, just after the last character of code before (line, col): where a
    missing closer or separator belongs."""
    n = line - 1
    text = _code(lines[n])[:col - 1].rstrip() if n < len(lines) else ""
    while not text and n > 0:
        n -= 1
        text = _code(lines[n]).rstrip()
    return n + 1, len(text) + 1


def _number_problem(text_line: str, col: int):
    """(column, message, unit or None) when the error at ``col`` lies in a malformed number (0.2.5,
    0x8) or in a unit-looking word after a number that is no unit (/sec, rad/s^3); else None."""
    from .units import UNITS
    i = col - 1
    if not 0 <= i < len(text_line) or not _RUN.match(text_line[i]):
        return None
    start, end = i, i
    while start > 0 and _RUN.match(text_line[start - 1]):
        start -= 1
    while end < len(text_line) and _RUN.match(text_line[end]):
        end += 1
    run = text_line[start:end]
    m = _NUMBER_RE.match(run)
    if m and (start == 0 or not re.match(r"[A-Za-z0-9_]", text_line[start - 1])):
        rest = run[m.end():]
        if not rest or i < start + m.end():
            return None   # (the error is at the number itself: no number was wanted there)
        if rest[0] in ".0123456789" or re.fullmatch(r"0[xXbBoO][0-9A-Za-z_]+", run):
            return start + 1, f"malformed number '{run}'", None
        if (rest[0].isalpha() or rest[0] in "%/") and rest not in UNITS:
            return start + 1, f"unknown unit '{rest}'", rest
        return None
    if m or not re.search(r"[A-Za-z%]", run) or run in UNITS:
        return None
    # a unit-looking word after a number and a space: at the number, like every other unit error
    before = text_line[:start]
    if before == before.rstrip():
        return None
    num = re.search(r"(?<![A-Za-z0-9_.])-?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$", before.rstrip())
    if num is None:
        return None
    return num.start() + 1, f"unknown unit '{run}'", run


def _parse_error(exc: lark.exceptions.LarkError, parsed_text: str, source: SourceText,
                 line_offset: int = 0, col_offset: int = 0, open_brackets=()) -> SpecError:
    """Map a lark error on ``parsed_text`` to a SpecError in ``source``.

    ``parsed_text`` is the file itself, or a string embedded in it (a YAML scalar)
    whose first character sits at line ``line_offset + 1``, column ``col_offset + 1``.

    Where the parser's position is not where the mistake is, the mistake is named where it is: a
    closer missing before the next statement (right after the last token before it), a comma
    missing between two arguments, a malformed number or an unknown unit (at the number), a keyword
    used as a level's name.
    """
    from .units import UNITS
    rep = Reporter(source)
    lines = parsed_text.splitlines() or [""]

    def place(line: int, col: int) -> SourceLoc:
        return SourceLoc(source.name, line + line_offset, col + (col_offset if line == 1 else 0))

    def opened(b) -> str:
        oline, ch, ocol = b
        return f"the '{ch}' opened at line {oline + line_offset}, column {ocol + (col_offset if oline == 1 else 0)}"

    line = getattr(exc, "line", 0) or 0
    col = getattr(exc, "column", 0) or 0
    at_end = isinstance(exc, lark.exceptions.UnexpectedEOF) or (
        isinstance(exc, lark.exceptions.UnexpectedToken) and exc.token.type == "$END")
    if at_end or line <= 0:
        accepts = getattr(exc, "accepts", None) or getattr(exc, "expected", None) or []
        words = _expected_words(accepts)
        hint = None
        if open_brackets:
            hint = f"{opened(open_brackets[-1])} is never closed"
        end = _end_before(lines, len(lines), len(lines[-1]) + 1)
        return rep.fail(place(*end), "unexpected end of input", expected=" or ".join(words) or None, hint=hint)
    loc = place(line, col)
    text_line = lines[line - 1] if line - 1 < len(lines) else ""
    bad = _number_problem(text_line, col)
    if bad is not None:
        column, message, unit = bad
        if unit is not None:
            return rep.fail(place(line, column), message, expected="a unit", choices=sorted(UNITS), near=unit)
        return rep.fail(place(line, column), message, expected="a number such as 8, 0.25 or 1e-3",
                        hint="numbers are decimal, with at most one '.'")
    if isinstance(exc, lark.exceptions.UnexpectedCharacters):
        ch = exc.char
        allowed = _expected_words(exc.allowed or [])
        msg = "unterminated string" if ch == '"' else f"unexpected character {ch!r}"
        return rep.fail(loc, msg, expected=" or ".join(allowed) if allowed else None)
    if isinstance(exc, lark.exceptions.UnexpectedToken):
        tok = exc.token
        accepts = exc.accepts or exc.expected or set()
        words = _expected_words(accepts)
        shown = "end of line" if tok.type == "_NL" else f"'{tok}'"
        code = _code(text_line)
        first = _WORD_RE.match(code.lstrip())
        first_col = len(code) - len(code.lstrip()) + 1
        starts_statement = first is not None and first.group() in STATEMENT_KEYWORDS
        # a bracket still open from an earlier line when the next statement starts: its closer is missing
        if open_brackets and starts_statement and open_brackets[-1][0] < line:
            b = open_brackets[-1]
            if b[1] == "{" or col == first_col:
                closer = _CLOSERS[b[1]]
                return rep.fail(place(*_end_before(lines, line, first_col)),
                                f"missing '{closer}': {opened(b)} is not closed",
                                hint=f"close it before the statement on line {line + line_offset}")
        if tok.type in ("NAME", "UNIT", "EXPR", "HARD", "TRUE", "FALSE") and col == 1 and line_offset == 0 \
                and "_LEVEL" in accepts:
            return rep.fail(loc, f"unknown statement {shown}", expected="a statement keyword",
                            choices=STATEMENT_KEYWORDS, near=str(tok))
        before_text = text_line[:col - 1]
        if tok.type == "LBRACE" and first is not None and first.group() == "level":
            word = re.search(r"([A-Za-z_][A-Za-z0-9_.\-]*)\s*$", before_text)
            if word and word.group(1) in RESERVED_WORDS and word.start(1) >= first_col + len("level"):
                name = word.group(1)
                return rep.fail(place(line, word.start(1) + 1),
                                f"'{name}' is a keyword of the spec language and cannot name a level",
                                hint=f"call it e.g. '{name}_level'")
        hint = None
        before = before_text.split()
        if tok.type in ("NAME", "UNIT") and str(tok).lower() in ("nan", "inf", "infinity") \
                and before_text.rstrip().endswith("-"):
            # '-inf mm': said like 'inf mm'
            return rep.fail(loc, f"'{tok}' is not allowed: quantities must be finite numbers",
                            expected="a number such as 0.5")
        if tok.type == "UNIT" and before and before[-1].lower().lstrip("+-") in ("nan", "inf", "infinity"):
            word = before[-1]
            return rep.fail(place(line, col - len(word) - 1 if col > len(word) else col),
                            f"'{word}' is not allowed: quantities must be finite numbers",
                            expected="a number such as 0.5")
        if tok.type in ("NAME", "NUMBER", "STRING") and "COMMA" in accepts:
            hint = "separate arguments with commas: key value, key value"
            # 'skin d_min 58 mm' reads as the argument skin = d_min: the comma is missing before d_min
            pair = re.search(r"(?:^|[(,])\s*([A-Za-z_][A-Za-z0-9_.\-]*)\s+([A-Za-z_][A-Za-z0-9_.\-]*)\s+$",
                             before_text)
            if pair and pair.group(2) not in ("true", "false"):
                return rep.fail(place(line, pair.start(2) + 1), f"missing ',' before '{pair.group(2)}'",
                                hint=f"'{pair.group(1)} {pair.group(2)}' reads as the argument "
                                     f"{pair.group(1)} = {pair.group(2)}: {hint}")
            # 'cells 8 radius 6 cm' reads 'radius' as the unit of 8: the comma is missing before it
            unit = re.search(r"(?<![A-Za-z0-9_.])(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s+([A-Za-z_][A-Za-z0-9_]*)\s+$",
                             before_text)
            if unit and unit.group(3) not in UNITS:
                return rep.fail(place(line, unit.start(3) + 1), f"missing ',' before '{unit.group(3)}'",
                                hint=f"'{unit.group(3)}' reads as the unit of {unit.group(1)}: {hint}")
        if open_brackets and open_brackets[-1][0] < line:
            hint = f"{opened(open_brackets[-1])} is never closed"
        return rep.fail(loc, f"unexpected {shown}", expected=" or ".join(words) if words else None, hint=hint)
    return rep.fail(loc, f"syntax error: {exc}")


def parse_text(source: SourceText) -> list:
    """Parse a ``*.stack`` source into a list of ``(keyword, loc, payload)`` statements."""
    text = source.text
    if not text.endswith("\n"):
        text += "\n"
    check_nesting(text, source, quotes='"')
    try:
        tree = _parser("start").parse(text)
        return _ToSyntax(source.name).transform(tree)
    except RecursionError:
        raise too_deep(source) from None
    except lark.exceptions.VisitError as exc:
        inner = exc.orig_exc
        if isinstance(inner, _ExprUnitError):
            raise _unit_error(inner, source) from None
        raise
    except lark.exceptions.UnexpectedInput as exc:
        raise _parse_error(exc, text, source, open_brackets=_parser("start").options.postlex.unclosed()) from None


def _unit_error(err: _ExprUnitError, source: SourceText) -> SpecError:
    from .units import UNITS
    if err.message is not None:
        return Reporter(source).fail(err.loc, err.message, hint="a unit must match what it is compared with; "
                                                              "a bare number is SI")
    return Reporter(source).fail(err.loc, f"unknown unit '{err.unit}'", expected="a unit",
                                 choices=sorted(UNITS), near=err.unit)


def parse_constraint_text(text: str, loc: SourceLoc, source: SourceText | None) -> ex.Constraint:
    """Parse a user expression written inside a YAML string that starts at ``loc``."""
    src = source if source is not None else SourceText(loc.file, text)
    check_nesting(text, src, loc.line - 1, loc.column - 1, quotes="", comment=None)
    try:
        tree = _embedded_parser("constraint").parse(text)
        return _ToSyntax(loc.file, line_offset=loc.line - 1, col_offset=loc.column - 1).transform(tree)
    except RecursionError:
        raise too_deep(src, loc.line, loc.column) from None
    except lark.exceptions.VisitError as exc:
        inner = exc.orig_exc
        if isinstance(inner, _ExprUnitError):
            raise _unit_error(inner, src) from None
        raise
    except lark.exceptions.UnexpectedInput as exc:
        raise _parse_error(exc, text, src, line_offset=loc.line - 1, col_offset=loc.column - 1) from None


def parse_list_text(text: str, loc: SourceLoc, source: SourceText | None) -> SynList:
    """Parse ``[1, 2, 3] cm`` written inside a YAML string that starts at ``loc``."""
    src = source if source is not None else SourceText(loc.file, text)
    check_nesting(text, src, loc.line - 1, loc.column - 1, quotes="", comment=None)
    try:
        tree = _embedded_parser("list").parse(text)
        return _ToSyntax(loc.file, line_offset=loc.line - 1, col_offset=loc.column - 1).transform(tree)
    except RecursionError:
        raise too_deep(src, loc.line, loc.column) from None
    except lark.exceptions.UnexpectedInput as exc:
        raise _parse_error(exc, text, src, line_offset=loc.line - 1, col_offset=loc.column - 1) from None
