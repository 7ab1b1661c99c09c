"""Every example in the README and the docs is checked: specs parse and resolve, snippets of
levels parse inside a spec that declares what they name, printed output matches the tool's,
Python runs, and every shell command is one the CLI accepts, naming files that exist."""
from __future__ import annotations

import re
import shlex

import numpy as np
import pytest

from lexstack.compiler.resolve import resolve
from lexstack.dsl import parse_spec
from lexstack.dsl.errors import SourceText

from conftest import ROOT

DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _blocks(path, lang: str = ""):
    """The fenced blocks of ``path`` whose info string is ``lang`` ('' for none), with their first line."""
    text = path.read_text(encoding="utf-8")
    out = []
    for m in re.finditer(r"^```([a-z]*)\n(.*?)^```", text, flags=re.S | re.M):
        if m.group(1) == lang:
            out.append((text.count("\n", 0, m.start()) + 2, m.group(2)))
    return out


def _all(lang: str, starts: str = ""):
    found = [(f"{p.name}:{line}", body) for p in DOCS for line, body in _blocks(p, lang) if body.startswith(starts)]
    assert found, (lang, starts)
    return found


@pytest.mark.parametrize("where,body", _all("", "robot "), ids=lambda x: x if ":" in str(x) else "")
def test_text_form_specs_parse_and_resolve(where, body):
    resolve(parse_spec(SourceText(where, body), "stack"))


@pytest.mark.parametrize("where,body", _all("yaml", "robot:"), ids=lambda x: x if ":" in str(x) else "")
def test_yaml_form_specs_parse_and_resolve(where, body):
    resolve(parse_spec(SourceText(where + ".stack.yaml", body), "yaml"))


# what the level snippets of the guide name: the UR5's skin (a ring, and a longer-range cover), its
# trajectory and a target
UR5_PRELUDE = """\
robot ur5
control velocity, dt 10 ms
sensor skin = proximity_ring(link upper_arm_link, cells 8, radius 6 cm, at 20 cm, range 6 cm)
sensor cover = link_cover(links [upper_arm_link, forearm_link], cells 32, range 20 cm)
reference trajectory = joint_trajectory()
reference goal = frame_target(position [0.1, 0, 0] m, relative true)
"""


@pytest.mark.parametrize("where,body", _all("", "level "), ids=lambda x: x if ":" in str(x) else "")
def test_level_snippets_parse_in_a_spec_that_declares_their_names(where, body):
    resolve(parse_spec(SourceText(where, UR5_PRELUDE + body), "stack"))


def test_the_inline_yaml_expression_example_parses():
    text = (ROOT / "docs" / "spec-language.md").read_text(encoding="utf-8")
    item = re.search(r"`(- expr: \{.*?\})`", text).group(1)
    resolve(parse_spec(SourceText("inline.stack.yaml", "robot: {model: ur5}\ncontrol: {mode: velocity, dt: 10 ms}\n"
                                  "stack:\n  " + item + "\n"), "yaml"))


def test_printed_check_output_is_what_check_prints(monkeypatch):
    """A block that starts with '$ lexstack check FILE' shows what that prints."""
    from lexstack.runtime.cli import check_file
    monkeypatch.chdir(ROOT)
    shown = [b for _, b in _all("", "$ lexstack check ")]
    for body in shown:
        command, *printed = body.rstrip("\n").split("\n")
        path = command.split()[-1]
        ok, report, _ = check_file(path)
        assert ok
        assert report.split("\n") == printed


def test_the_error_example_is_what_check_prints_for_that_typo(tmp_path, monkeypatch):
    """The guide's sample error is the real rendering of the misspelt link in the bundled spec."""
    from lexstack.dsl import SpecError, load_spec
    (_, shown), = [b for b in _blocks(ROOT / "docs" / "spec-language.md") if b[1].startswith("specs/ur5_skin.stack:")]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "specs").mkdir()
    text = (ROOT / "specs" / "ur5_skin.stack").read_text(encoding="utf-8")
    (tmp_path / "specs" / "ur5_skin.stack").write_text(text.replace("link upper_arm_link", "link upper_arm_lnk"),
                                                       encoding="utf-8")
    with pytest.raises(SpecError) as info:
        resolve(load_spec("specs/ur5_skin.stack"))
    assert info.value.render() == shown.rstrip("\n")


def test_readme_python_fragment_runs(monkeypatch):
    """The README's fragment runs once its free names (q, v, distances) are given."""
    import lexstack
    monkeypatch.chdir(ROOT)
    (_, code), = _blocks(ROOT / "README.md", "python")
    scope = {"q": np.zeros(6), "v": np.zeros(6), "distances": np.full(8, np.inf)}
    exec(compile(code, "README.md", "exec"), scope)
    assert scope["step"].status is lexstack.StepStatus.OK


def _commands():
    """Every command of the sh blocks: (where, argv), continuation lines joined, comments dropped."""
    out = []
    for p in DOCS:
        for line, body in _blocks(p, "sh"):
            for k, cmd in enumerate(body.replace("\\\n", " ").split("\n")):
                for part in cmd.split("&&"):
                    argv = shlex.split(part, comments=True)
                    if argv:
                        out.append((f"{p.name}:{line + k}", argv))
    assert out
    return out


# argument placeholders in the docs that are not files of the repository
PLACEHOLDERS = {"..."}


@pytest.mark.parametrize("where,argv", _commands(), ids=lambda x: x if isinstance(x, str) else "")
def test_shell_commands_are_accepted_and_name_existing_files(where, argv):
    from lexstack.cli import build_parser
    tool, *rest = argv
    if tool == "pip":
        assert rest[0] == "install", where
        return
    if tool == "pytest":
        return
    if tool == "python":
        assert (ROOT / rest[0]).is_file(), f"{where}: {rest[0]} does not exist"
        return
    assert tool == "lexstack", f"{where}: unexpected command {tool}"
    if PLACEHOLDERS & set(rest):
        return
    args = build_parser().parse_args(rest)           # argparse exits (fails the test) on a wrong option
    for name in ("spec", "scenario", "file"):
        value = getattr(args, name, None)
        if isinstance(value, str):
            assert (ROOT / value).is_file(), f"{where}: {value} does not exist"
    for value in getattr(args, "files", None) or ():
        assert (ROOT / value).is_file() or list(ROOT.glob(value)), f"{where}: {value} matches nothing"
