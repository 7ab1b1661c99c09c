"""What the check-and-run mutation fuzzer (benchmarks/mutation_fuzz.py) found, each as a test: the
mutant is refused by ``check`` with a message at its line, or it runs — never a traceback."""
from __future__ import annotations

import pytest

from lexstack.runtime.cli import main

from conftest import SPECS

TALOS = (SPECS / "talos_balance.stack.yaml").read_text()
FR3 = (SPECS / "fr3_velocity.stack").read_text()


def refused(tmp_path, capsys, name: str, text: str, *fragments: str) -> None:
    path = tmp_path / name
    path.write_text(text)
    assert main(["check", "--no-dry-run", str(path)]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err
    for fragment in fragments:
        assert fragment in err, err


def test_a_contact_on_a_joints_frame_is_refused(tmp_path, capsys):
    refused(tmp_path, capsys, "t.stack.yaml", TALOS.replace("frame: right_sole_link", "frame: leg_left_4_joint"),
            "unknown link 'leg_left_4_joint'")


def test_a_friction_cone_on_a_contact_without_forces_is_refused(tmp_path, capsys):
    text = TALOS.replace("- friction_cone: {contacts: [left_sole, right_sole]}", "- friction_cone: {contacts: "
                         "[left_sole, right_sole]}\n      - force_regularization: {contacts: [left_sole]}")
    text = text.replace("equations_of_motion: {contacts: [left_sole, right_sole]}",
                        "equations_of_motion: {contacts: [right_sole]}")
    refused(tmp_path, capsys, "t.stack.yaml", text, "contact(s) left_sole of 'friction_cone' are not in "
            "equations_of_motion", "contact(s) left_sole of 'force_regularization'")


@pytest.mark.parametrize("change, fragment", [
    (("dt 1 ms", "dt 1e-297 ms"), "'dt' must be ≥ 0.01 ms"),
    (("dt 1 ms", "dt 1000000 ms"), "'dt' must be ≤ 1 s"),
])
def test_control_periods_outside_10_us_to_1_s_are_refused(tmp_path, capsys, change, fragment):
    assert change[0] in FR3
    refused(tmp_path, capsys, "f.stack", FR3.replace(*change), fragment)


def test_a_billion_rays_per_cell_is_refused_at_once(tmp_path, capsys):
    text = (SPECS / "ur5_skin.stack").read_text().replace("rays 5", "rays 1000000000")
    refused(tmp_path, capsys, "u.stack", text, "'rays' must be ≤ 64")


def test_a_sole_corner_a_billion_metres_away_is_refused(tmp_path, capsys):
    text = TALOS.replace("[0.1, 0.065, 0], [0.1, -0.065, 0]", "[0.1, 1000000000, 0], [0.1, -0.065, 0]", 1)
    refused(tmp_path, capsys, "t.stack.yaml", text, "must be ≤ 10 m")


def test_an_mjcf_robot_with_a_floating_base_loads(tmp_path, capsys):
    spec = tmp_path / "arm.stack"
    spec.write_text(f'robot mjcf "{SPECS / "robots" / "arm3.xml"}", base floating\ncontrol velocity, dt 10 ms\n'
                    "reference goal = joint_posture(q [0.3, 0.2, -0.4] rad)\nlevel posture(goal, gain 1 /s)\n")
    assert main(["check", str(spec)]) == 0
    assert main(["run", str(spec), "--duration", "0.1", "--no-progress", "--json"]) == 0
    assert "Traceback" not in capsys.readouterr().err


def test_a_cell_list_without_cells_is_refused_at_its_cells(tmp_path, capsys):
    text = FR3.replace("level commands {", "sensor s1 = cell_list(cells [], range 0.3)\n"
                       "level velocity_damper(sensors s1, d_min 200 mm, gain 7 1/s)\nlevel commands {", 1)
    refused(tmp_path, capsys, "t.stack", text, "'s1' lists no cells", "expected: at least one cell(")


def test_a_friction_coefficient_near_zero_keeps_corner_forces_instead_of_failing(tmp_path):
    """μ = 3e-7 makes the soles' wrench cone nearly a ray, whose faces are not facets: the contact
    keeps its corner forces (the same wrenches) and the spec compiles."""
    from lexstack.compiler.resolve import resolve
    from lexstack.compiler.stack import compile_spec
    from lexstack.dsl import load_spec
    path = tmp_path / "t.stack.yaml"
    path.write_text(TALOS.replace("mu: 0.3", "mu: 3e-07", 1))
    spec = load_spec(path)
    compiled = compile_spec(spec, resolve(spec))
    assert not compiled.contacts["left_sole"].wrench and compiled.contacts["right_sole"].wrench


def test_a_sole_whose_corners_are_nearly_degenerate_keeps_corner_forces():
    """One corner moved in to x = 1 cm and another lifted by 1 nm: the wrench cone's faces are not
    facets any more, so the contact keeps its corner forces and the spec compiles."""
    from lexstack.compiler.resolve import resolve
    from lexstack.compiler.stack import compile_spec
    from lexstack.dsl import load_spec
    import tempfile
    from pathlib import Path
    text = TALOS                                  # the fuzzer's was talos_chance: the same contacts
    old = "corners: [[0.1, 0.065, 0], [0.1, -0.065, 0], [-0.1, -0.065, 0], [-0.1, 0.065, 0]]"
    new = "corners: [[0.01, 0.065, 0], [0.1, -0.065, 0], [-0.1, -0.065, 1e-09], [-0.1, 0.065, 0]]"
    head, _, tail = text.rpartition(old)          # the right sole's, as the fuzzer changed it
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "t.stack.yaml"
        path.write_text(head + new + tail)
        spec = load_spec(path)
        compiled = compile_spec(spec, resolve(spec))
    assert not compiled.contacts["right_sole"].wrench


def test_a_scenario_of_31_years_is_refused_at_its_duration(tmp_path, capsys):
    """A crossing obstacle's path is drawn over the whole duration when the file is read: 10¹² ms
    took hours to check. At most a day, refused at the value."""
    text = (SPECS / "scenarios" / "ur5-cell-20min.yaml").read_text().replace("duration: 1200 s",
                                                                              "duration: 1000000000000 ms")
    path = tmp_path / "long.yaml"
    path.write_text(text)
    assert main(["check", "--no-dry-run", str(path)]) == 1
    err = capsys.readouterr().err
    assert "'duration' must be ≤ 86400 s" in err and f"{path}:" in err and "Traceback" not in err
