"""`lexstack schema --format json-schema`: generated from the parsers' schema, it accepts every
bundled YAML file (and what `fmt --to yaml` writes) and rejects structural mistakes."""
from __future__ import annotations

import json

import jsonschema
import pytest
import yaml

from lexstack.dsl import load_spec, to_yaml
from lexstack.dsl.json_schema import json_schema
from lexstack.runtime.cli import main

from conftest import SPECS

YAML_FILES = sorted(list(SPECS.glob("*.stack.yaml")) + list((SPECS / "scenarios").glob("*.yaml")))


@pytest.fixture(scope="module")
def validator():
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def test_the_cli_prints_it(capsys):
    assert main(["schema", "--format", "json-schema"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(json.dumps(json_schema()))


@pytest.mark.parametrize("path", YAML_FILES, ids=lambda p: p.name)
def test_every_bundled_yaml_file_is_valid(validator, path):
    errors = list(validator.iter_errors(yaml.safe_load(path.read_text())))
    assert not errors, [e.message for e in errors]


@pytest.mark.parametrize("name", ["ur5_skin.stack", "arm3_mjcf.stack"])
def test_what_fmt_writes_is_valid(validator, name):
    doc = yaml.safe_load(to_yaml(load_spec(SPECS / name)))
    assert not list(validator.iter_errors(doc))


BAD = [
    ("unknown section", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\nstak: []\nstack: []\n"),
    ("unknown task kind", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\nstack:\n  - joint_limit: {}\n"),
    ("unknown parameter", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\n"
                          "stack:\n  - joint_limits: {gian: 1 /s}\n"),
    ("hard is not a boolean", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\n"
                              "stack:\n  - {level: a, hard: maybe, tasks: [{joint_limits: {gain: 1 /s}}]}\n"),
    ("a choice outside its values", "robot: {model: ur5}\ncontrol: {mode: sideways, dt: 10 ms}\nstack: []\n"),
    ("scenario with an unknown section", "scenario: x\nduration: 1 s\nobstacle: []\n"),
]


@pytest.mark.parametrize("name,text", BAD, ids=[b[0] for b in BAD])
def test_it_rejects_structural_mistakes(validator, name, text):
    assert list(validator.iter_errors(yaml.safe_load(text)))
