"""Text <-> YAML round trips: writing a Spec in either form and reading it back is the identity."""
from __future__ import annotations

import pytest
from hypothesis import given, settings

from lexstack.dsl import load_spec, parse_spec, to_text, to_yaml
from lexstack.dsl import spec as S
from lexstack.dsl.errors import SourceText

from conftest import SPECS
from spec_strategies import constraints, specs


def _read(text: str, fmt: str):
    return parse_spec(SourceText("generated." + ("stack" if fmt == "stack" else "stack.yaml"), text), fmt)


# generated fractions above 1 that no percentage reads back to exactly are written bare (a warning)
@pytest.mark.filterwarnings("ignore::lexstack.dsl.SpecWarning")
@settings(max_examples=300)
@given(specs())
def test_text_to_spec_to_yaml_to_spec(spec):
    text = to_text(spec)
    from_text = _read(text, "stack")
    assert from_text == spec, text
    yaml_text = to_yaml(from_text)
    from_yaml = _read(yaml_text, "yaml")
    assert from_yaml == spec, yaml_text
    # and the text written from the YAML-read spec is the same text
    assert to_text(from_yaml) == text


@settings(max_examples=300)
@given(constraints())
def test_expression_print_parse(c):
    from lexstack.dsl.expr import format_constraint
    from lexstack.dsl.text_frontend import parse_constraint_text
    from lexstack.dsl.errors import SourceLoc
    text = format_constraint(c)
    assert parse_constraint_text(text, SourceLoc("e", 1, 1), None) == c, text


@pytest.mark.parametrize("path", sorted(p.name for p in SPECS.glob("*.stack*")))
def test_bundled_specs_round_trip(path):
    spec = load_spec(SPECS / path)
    assert _read(to_text(spec), "stack") == spec
    assert _read(to_yaml(spec), "yaml") == spec


def test_text_and_yaml_bundles_are_the_same_controller():
    assert load_spec(SPECS / "ur5_skin.stack") == load_spec(SPECS / "ur5_skin.stack.yaml")


@pytest.mark.filterwarnings("ignore::lexstack.dsl.SpecWarning")
def test_every_registered_task_kind_is_drawn():
    """The round trip's specs hold every kind the task registry knows: a new kind is fuzzed without
    editing the strategies (they read the registry, the kind's modes and its references)."""
    from hypothesis import HealthCheck
    seen: set[str] = set()

    @settings(max_examples=400, database=None, derandomize=True, suppress_health_check=list(HealthCheck))
    @given(specs())
    def draw(spec):
        seen.update(t.KIND for _, t in spec.tasks())
    draw()
    assert seen == set(S.TASKS_BY_KIND), sorted(set(S.TASKS_BY_KIND) - seen)
