"""The documentation agrees with the code."""
from __future__ import annotations

import re

from lexstack.dsl import spec as S
from lexstack.dsl.reference import BEGIN, END, reference_markdown

from conftest import ROOT


def test_spec_language_reference_is_current():
    text = (ROOT / "docs" / "spec-language.md").read_text(encoding="utf-8")
    generated = text[text.index(BEGIN): text.index(END) + len(END)] + "\n"
    assert generated == reference_markdown(), "run: python -m lexstack.dsl.reference --write docs/spec-language.md"


def test_every_task_kind_has_an_example_in_the_guide():
    text = (ROOT / "docs" / "spec-language.md").read_text(encoding="utf-8")
    guide = text[: text.index(BEGIN)]
    for kind in S.TASKS_BY_KIND:
        assert re.search(rf"\b{kind}\(", guide), kind
    for cls in S.SENSOR_KINDS + S.CONTACT_KINDS + S.UNCERTAINTY_KINDS + S.REFERENCE_KINDS:
        assert re.search(rf"\b{cls.KIND}\(", guide), cls.KIND


def test_guide_examples_parse():
    """Every fenced text-form example that starts with 'robot' is a valid spec."""
    from lexstack.compiler.resolve import resolve
    from lexstack.dsl import parse_spec
    from lexstack.dsl.errors import SourceText
    text = (ROOT / "docs" / "spec-language.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```\n(robot .*?)```", text, flags=re.S)
    assert blocks
    for b in blocks:
        resolve(parse_spec(SourceText("doc.stack", b), "stack"))


def test_api_guide_example_runs(monkeypatch):
    """The first Python example of docs/api.md runs as written (from the repository root)."""
    import lexstack
    text = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    code = re.search(r"```python\n(.*?)```", text, flags=re.S).group(1)
    monkeypatch.chdir(ROOT)
    scope: dict = {}
    exec(compile(code, "docs/api.md", "exec"), scope)
    assert scope["step"].status is lexstack.StepStatus.OK
    assert scope["step"].command.shape == (6,)


def test_every_error_class_has_the_one_root():
    import inspect
    import lexstack
    from lexstack.compiler import codegen, kinematics, lowering, robots, skin, stack
    from lexstack.dsl import units
    from lexstack.runtime import cli, controller, hqp, references, sweep
    for module in (codegen, kinematics, lowering, robots, skin, stack, units, cli, controller, hqp, references,
                   sweep):
        for name, obj in vars(module).items():
            if inspect.isclass(obj) and issubclass(obj, Exception) and obj.__module__ == module.__name__:
                assert issubclass(obj, lexstack.LexstackError), f"{module.__name__}.{name}"


def test_the_scenario_examples_pass_check_with_their_spec(tmp_path):
    """Every YAML example of a scenario in the docs is valid, and valid against the spec it runs with."""
    from lexstack.runtime.cli import check_against, check_file
    text = (ROOT / "docs" / "spec-language.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```yaml\n(scenario: .*?)```", text, flags=re.S)
    assert blocks
    for i, b in enumerate(blocks):
        path = tmp_path / f"example{i}.yaml"
        path.write_text(b, encoding="utf-8")
        ok, report, _ = check_file(str(path))
        assert ok, report
        ok, report, _ = check_against(str(ROOT / "specs" / "ur5_skin.stack"), str(path))
        assert ok, report
