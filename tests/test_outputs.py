"""What a run reports: the distance_damper's distances (checked against pinocchio's geometry), the
clearance's cap, the joints a plot draws, an error object from ``run --json``, bundled names in
``check``."""
from __future__ import annotations

import json

import numpy as np
import pinocchio as pin

from lexstack.compiler.robots import load_robot
from lexstack.runtime.cli import main
from lexstack.runtime.report import moved_most

from conftest import SPECS

ARM3 = SPECS / "robots" / "arm3.xml"


def test_distance_damper_distances_are_logged_and_summarised(tmp_path, capsys):
    """Within ``influence`` the logged distance is the spheres' surface distance computed by
    pinocchio from the logged joints; the summary has its minimum; beyond influence it is NaN."""
    spec = tmp_path / "arm.stack"
    spec.write_text(f'robot mjcf "{ARM3}"\ncontrol velocity, dt 10 ms\n'
                    "reference goal = joint_posture(q [1.0, 0.5, -0.8] rad)\n"
                    "level keep_off = distance_damper(link3, other base_link, at [25, 0, 0] cm, "
                    "other_at [20, 20, 40] cm, radius 3 cm, other_radius 5 cm, d_min 2 cm, influence 30 cm, "
                    "gain 1 /s)\nlevel posture(goal, gain 1 /s)\n")
    log = tmp_path / "log.npz"
    assert main(["run", str(spec), "--duration", "3", "--json", "--no-progress", "--log", str(log)]) == 0
    summary = json.loads(capsys.readouterr().out)
    data = np.load(log)
    q, d = data["q"], data["distance_m"][:, 0]
    robot = load_robot(mjcf=ARM3)
    pdata = robot.model.createData()
    truth = []
    for qk in q:
        pin.framesForwardKinematics(robot.model, pdata, qk)
        a = pdata.oMf[robot.frame_id("link3")].act(np.array([0.25, 0.0, 0.0]))
        b = pdata.oMf[robot.frame_id("base_link")].act(np.array([0.2, 0.2, 0.4]))
        truth.append(np.linalg.norm(a - b) - 0.08)
    truth = np.array(truth)
    inside = truth < 0.30 - 1e-6
    assert inside.any() and (~inside).any()                  # the run crossed the influence
    np.testing.assert_allclose(d[inside], truth[inside], atol=1e-9)
    assert np.isnan(d[truth > 0.30 + 1e-6]).all()
    assert abs(summary["distance_min_m"] - truth[inside].min()) < 1e-9


def test_the_clearance_says_its_cap(capsys):
    assert main(["run", "ur5_skin.stack", "--scenario", "ur5-test2.yaml", "--duration", "0.5", "--json",
                 "--no-progress"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["clearance_cap_m"] == 0.2 and summary["min_clearance_m"] <= 0.2


def test_the_plot_draws_the_joints_that_moved_most():
    q = np.zeros((50, 6))
    q[:, 4] = np.linspace(0, 1, 50)
    q[:, 1] = np.linspace(0, -0.5, 50)
    q[:, 5] = np.linspace(0, 0.1, 50)
    assert moved_most(q, 3) == [1, 4, 5]
    assert moved_most(np.zeros((5, 6)), 3) == [0, 1, 2]


def test_run_json_prints_an_error_object(tmp_path, capsys):
    spec = tmp_path / "bad.stack"
    spec.write_text("robot ur5\ncontrol velocity, dt 10 ms\nlevel posture(nowhere, gain 1 /s)\n")
    assert main(["run", str(spec), "--json"]) == 1
    out, err = capsys.readouterr()
    obj = json.loads(out)
    assert obj["ok"] is False and obj["error"]["exit_code"] == 1
    d = obj["error"]["diagnostics"][0]
    assert d["line"] == 3 and "nowhere" in d["message"]
    assert "bad.stack:3:" in err


def test_check_takes_a_bundled_name_as_run_does(capsys, monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    assert main(["check", "--no-dry-run", "ur5_skin.stack", "ur5-test1.yaml"]) == 0
    assert "ur5-test1.yaml: ok with" in capsys.readouterr().out
