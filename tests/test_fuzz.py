"""Fuzzing: random mutations of every bundled file raise SpecError or load — never anything else."""
from __future__ import annotations

import pytest
from hypothesis import given, settings, strategies as st

from lexstack.dsl import SpecError, parse_spec
from lexstack.dsl.errors import Reporter, SourceText
from lexstack.dsl.scenario import parse_scenario

from conftest import SPECS

SPEC_FILES = sorted(p for p in SPECS.glob("*.stack*"))
SCENARIO_FILES = sorted((SPECS / "scenarios").glob("*.yaml"))
GARBAGE = ["@", "((", ")", "]", "[", "{", "}", ":", "-", ",", "=", '"', "'", "#", "\t", "  ", "0", "-1e309",
           "1e999", "nan", "inf", "mm", "/s", "%", "level", "robot", "hard", "expr(", "in", "==", "<=", "\n",
           "\\", "*", "&a", "!!python/object", "~", "null", "true", "[1, 2] deg", "— ü", "\x00", "9" * 30]


@st.composite
def mutated(draw, paths):
    path = draw(st.sampled_from(paths))
    lines = path.read_text(encoding="utf-8").splitlines(keepends=True)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["delete", "duplicate", "swap", "garble", "insert", "cut", "token_swap"]))
        if not lines:
            lines = ["\n"]
        i = draw(st.integers(0, len(lines) - 1))
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op in ("garble", "insert"):
            line = lines[i]
            pos = draw(st.integers(0, len(line)))
            junk = draw(st.one_of(st.sampled_from(GARBAGE), st.text(max_size=4)))
            end = pos + (draw(st.integers(0, 4)) if op == "garble" else 0)
            lines[i] = line[:pos] + junk + line[end:]
        elif op == "cut":
            line = lines[i]
            a = draw(st.integers(0, len(line)))
            b = draw(st.integers(a, len(line)))
            lines[i] = line[:a] + line[b:]
        elif op == "token_swap":
            toks = lines[i].split(" ")
            if len(toks) > 1:
                a = draw(st.integers(0, len(toks) - 1))
                b = draw(st.integers(0, len(toks) - 1))
                toks[a], toks[b] = toks[b], toks[a]
                lines[i] = " ".join(toks)
    return path, "".join(lines)


def _load_spec(path, text):
    from lexstack.compiler.resolve import resolve
    fmt = "stack" if path.name.endswith(".stack") else "yaml"
    source = SourceText(str(path), text)
    spec = parse_spec(source, fmt)
    resolve(spec, Reporter(source))


@settings(max_examples=1500)
@given(mutated(SPEC_FILES))
def test_mutated_specs_raise_only_spec_error(case):
    path, text = case
    try:
        _load_spec(path, text)
    except SpecError as err:
        d = err.first
        assert d.loc.file == str(path)
        assert d.message
        err.render()


@settings(max_examples=700)
@given(mutated(SCENARIO_FILES))
def test_mutated_scenarios_raise_only_spec_error(case):
    from lexstack.compiler.resolve import check_scenario_against
    from lexstack.compiler.robots import ASSETS, load_robot
    path, text = case
    source = SourceText(str(path), text)
    try:
        scen = parse_scenario(source)
        if scen.robot in ASSETS:
            rep = Reporter(source)
            check_scenario_against(scen, None, load_robot(model=scen.robot,
                                                          floating=ASSETS[scen.robot].base == "floating"), rep)
            rep.raise_if_any()
    except SpecError as err:
        assert err.first.message
        err.render()


@pytest.mark.parametrize("path", SPEC_FILES + SCENARIO_FILES, ids=lambda p: p.name)
def test_truncations_raise_only_spec_error(path):
    """Every prefix of every file (cut at each line and mid-line)."""
    text = path.read_text(encoding="utf-8")
    cuts = sorted(set(range(0, len(text), 7)) | {i for i, c in enumerate(text) if c == "\n"})
    for cut in cuts:
        try:
            if path.suffix == ".stack" or path.name.endswith(".stack.yaml"):
                _load_spec(path, text[:cut])
            else:
                parse_scenario(SourceText(str(path), text[:cut]))
        except SpecError:
            pass
