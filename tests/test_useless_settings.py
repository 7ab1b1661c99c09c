"""Safety settings that are legal words but protect nothing are refused by ``check`` at their place
(exit 1, file:line:column, the problem named), instead of a user believing collision avoidance is on."""
from __future__ import annotations

import pytest

from lexstack.runtime.cli import main

from conftest import SPECS

HEAD = "robot ur5\ncontrol velocity, dt 10 ms\n"


@pytest.mark.parametrize("body, line_col, phrase", [
    ("level d = distance_damper(forearm_link, other forearm_link, other_at [0, 0, 10] cm, radius 5 cm, "
     "other_radius 5 cm, d_min 2 cm, gain 1 /s)\n", "3:47", "both spheres are on link 'forearm_link'"),
    ("level d = distance_damper(forearm_link, other base_link, radius 5 cm, other_radius 5 cm, d_min 5 cm, "
     "influence 3 cm, gain 1 /s)\n", "3:", "influence 3 cm is not beyond d_min 5 cm"),
    ("level expr(position(tool0)[2] in [50 cm, 30 cm], gain 1 /s)\n", "3:35", "the interval's ends are reversed"),
])
def test_a_spec_setting_that_protects_nothing_is_refused(tmp_path, capsys, body, line_col, phrase):
    spec = tmp_path / "s.stack"
    spec.write_text(HEAD + body)
    assert main(["check", str(spec)]) == 1
    err = capsys.readouterr().err
    assert f"s.stack:{line_col}" in err and phrase in err and "Traceback" not in err


def test_a_scenario_trajectory_without_waypoints_is_refused(tmp_path, capsys):
    sc = tmp_path / "empty.yaml"
    sc.write_text("scenario: empty\nrobot: ur5\nduration: 2 s\ntrajectory:\n  reference: trajectory\n  waypoints: []\n")
    assert main(["check", str(SPECS / "ur5_skin.stack"), str(sc)]) == 1
    err = capsys.readouterr().err
    assert "empty.yaml:6:14: error: the trajectory for reference 'trajectory' has no waypoints" in err


def test_an_absurd_friction_coefficient_is_refused(tmp_path, capsys):
    text = (SPECS / "talos_balance.stack.yaml").read_text().replace("mu: 0.3", "mu: 1e7")
    spec = tmp_path / "mu.stack.yaml"
    spec.write_text(text)
    assert main(["check", str(spec)]) == 1
    assert "'mu' must be ≤ 10, got 1e7" in capsys.readouterr().err


def test_rows_along_rays_of_cells_with_one_ray_are_warned_about(tmp_path, capsys):
    """``along rays`` on cells that cast a single ray changes nothing: check says so at its place."""
    text = (SPECS / "ur5_skin.stack").read_text().replace("rays 5, cone 22.5 deg, ", "", 1)
    assert "along rays" in text and "rays 5" not in text
    spec = tmp_path / "one_ray.stack"
    spec.write_text(text)
    assert main(["check", "--no-dry-run", str(spec)]) == 0
    err = capsys.readouterr().err
    assert "one_ray.stack:" in err and "'along rays' gives the rows 'along normal' gives" in err
    assert main(["check", "--no-dry-run", str(SPECS / "ur5_skin.stack")]) == 0
    assert "along rays" not in capsys.readouterr().err
