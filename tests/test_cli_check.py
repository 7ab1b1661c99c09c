"""`lexstack check` and `lexstack fmt` as a user runs them."""
from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from lexstack.dsl import load_spec
from lexstack.runtime.cli import main

from conftest import SPECS

BUNDLED = sorted(str(p) for p in list(SPECS.glob("*.stack")) + list(SPECS.glob("*.stack.yaml"))
                 + list((SPECS / "scenarios").glob("*.yaml")))


def test_all_bundled_files_are_valid(capsys):
    assert main(["check", *BUNDLED]) == 0
    out = capsys.readouterr().out
    assert "ur5_skin.stack: ok" in out
    assert "2. velocity_damper [8 cells]" in out


@pytest.mark.parametrize("path", BUNDLED, ids=lambda p: p.rsplit("/", 1)[-1])
@pytest.mark.parametrize("line_no", [1, 3, 6])
def test_garbage_line_is_reported_at_its_line(tmp_path, capsys, path, line_no):
    lines = open(path, encoding="utf-8").read().splitlines(keepends=True)
    line_no = min(line_no, len(lines))
    lines.insert(line_no - 1, "@@ garbage ) ] }\n")
    bad = tmp_path / path.rsplit("/", 1)[-1]
    bad.write_text("".join(lines), encoding="utf-8")
    assert main(["check", "--json", str(bad)]) == 1
    report = json.loads(capsys.readouterr().out)
    first = report["errors"][0]
    assert first["file"] == str(bad)
    assert first["line"] == line_no
    assert set(first) == {"file", "line", "column", "message", "hint"}


@pytest.mark.parametrize("name", ["ur5_skin.stack", "ur5_skin.stack.yaml"])
def test_misspelled_link_gets_the_right_suggestion(tmp_path, capsys, name):
    text = (SPECS / name).read_text(encoding="utf-8")
    line_no = next(i for i, text_line in enumerate(text.splitlines(), 1) if "upper_arm_link" in text_line)
    bad = tmp_path / name
    bad.write_text(text.replace("upper_arm_link", "upper_arm_lnk"), encoding="utf-8")
    assert main(["check", str(bad)]) == 1
    err = capsys.readouterr().err
    assert f"{bad}:{line_no}:" in err
    assert "unknown link 'upper_arm_lnk'" in err
    assert "did you mean 'upper_arm_link'" in err
    assert "Traceback" not in err


def test_usage_errors_exit_2(capsys):
    assert main(["check"]) == 2
    assert main(["frobnicate"]) == 2
    assert main(["fmt", str(SPECS / "ur5_skin.stack"), "--to", "json"]) == 2


def test_unknown_file_type_and_missing_file(tmp_path, capsys):
    other = tmp_path / "notes.txt"
    other.write_text("hello")
    assert main(["check", str(other), str(tmp_path / "missing.stack")]) == 1
    err = capsys.readouterr().err
    assert "unknown file type" in err and "file not found" in err


def test_fmt_to_yaml_round_trips(tmp_path):
    out = tmp_path / "ur5_skin.stack.yaml"
    assert main(["fmt", str(SPECS / "ur5_skin.stack"), "--to", "yaml", "-o", str(out)]) == 0
    assert load_spec(out) == load_spec(SPECS / "ur5_skin.stack")
    back = tmp_path / "again.stack"
    assert main(["fmt", str(out), "--to", "stack", "-o", str(back)]) == 0
    assert load_spec(back) == load_spec(SPECS / "ur5_skin.stack")


@pytest.mark.skipif(shutil.which("lexstack") is None, reason="console script not on PATH")
def test_console_script_never_prints_a_traceback(tmp_path):
    bad = tmp_path / "x.stack"
    bad.write_text("robot ur5\ncontrol velocity, dt -1 ms\nlevel nonsense(\n")
    proc = subprocess.run(["lexstack", "check", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr and f"{bad}:" in proc.stderr


def test_an_uncertainty_no_task_uses_is_a_warning_at_its_name_and_check_still_passes(tmp_path, capsys):
    robust = (SPECS / "talos_robust.stack.yaml").read_text()
    unused = tmp_path / "unused.stack.yaml"
    unused.write_text(robust.replace(", robust: [links]", ""))         # the polytope stays declared
    arm = tmp_path / "arm.stack"
    arm.write_text('robot ur5\ncontrol velocity, dt 10 ms\nuncertainty arm = polytope(["*"], mass 10 %)\n'
                   'level joint_limits(gain 0.2 /s)\n')
    for path, name, line in ((unused, "links", 25), (arm, "arm", 3)):
        assert main(["check", str(path)]) == 0
        err = capsys.readouterr().err
        assert f"{path}:{line}:" in err and f"warning: uncertainty '{name}' is declared but no task uses it" in err
        assert f"'robust [{name}]'" in err
    # the bundled specs use every uncertainty they declare: no warning
    import warnings
    from lexstack.dsl import SpecWarning
    with warnings.catch_warnings():
        warnings.simplefilter("error", SpecWarning)
        for p in BUNDLED:
            if ".stack" in p:
                load_spec(p)


def test_check_takes_the_scenario_as_run_does(capsys):
    """`check SPEC --scenario F` (run's form) checks the pair as `check SPEC F` does; a spec given as
    --scenario, or nothing to check at all, is a usage error (exit 2) that says what to do."""
    spec, scenario = str(SPECS / "ur5_skin.stack"), str(SPECS / "scenarios" / "ur5-test1.yaml")
    assert main(["check", "--no-dry-run", spec, scenario]) == 0
    as_files = capsys.readouterr().out
    assert main(["check", "--no-dry-run", spec, "--scenario", scenario]) == 0
    assert capsys.readouterr().out == as_files
    assert "ur5-test1.yaml: ok with" in as_files
    assert main(["check", scenario, "--scenario", spec]) == 2
    assert "not a scenario file" in capsys.readouterr().err
    assert main(["check"]) == 2
    assert "name at least one FILE" in capsys.readouterr().err
