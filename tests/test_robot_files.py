"""Robot files the project was not built with: what would fail later is refused by ``check`` with
the link's or joint's name (exit 1), what is legal but would mislead is a warning, and nothing that
``check`` accepts raises a traceback in ``run``."""
from __future__ import annotations

from pathlib import Path

from lexstack.compiler.robots import robots_dir
from lexstack.runtime.cli import main

ARM = """<robot name="two_link">
  <link name="base"/>
  <link name="upper">{upper}</link>
  <link name="lower"><inertial><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>
    <limit lower="{lower}" upper="{upper_limit}" velocity="2" effort="10"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="lower"/><origin xyz="0.3 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="2" effort="10"/></joint>
</robot>
"""
MASSIVE = '<inertial><mass value="2"/><inertia ixx="0.02" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>'


def spec_for(tmp_path: Path, urdf: str, name: str = "arm") -> Path:
    (tmp_path / f"{name}.urdf").write_text(urdf)
    spec = tmp_path / f"{name}.stack"
    spec.write_text(f'robot urdf "{name}.urdf"\ncontrol velocity, dt 10 ms\n'
                    "reference goal = joint_posture(q [0.5, 0.5] rad)\n"
                    "level velocity_limits(max 2 rad/s)\nlevel posture(goal, gain 1 /s)\n")
    return spec


def test_a_moving_link_without_mass_is_refused_at_check(tmp_path, capsys):
    spec = spec_for(tmp_path, ARM.format(upper="", lower=-2, upper_limit=2))
    assert main(["check", str(spec)]) == 1
    err = capsys.readouterr().err
    assert "arm.stack:1:1: error: robot file arm.urdf: link 'upper' (joint 'shoulder') has mass 0" in err
    assert "Traceback" not in err


def test_a_joint_whose_limits_are_reversed_is_refused_at_check(tmp_path, capsys):
    spec = spec_for(tmp_path, ARM.format(upper=MASSIVE, lower=1, upper_limit=-1))
    assert main(["check", str(spec)]) == 1
    assert "joint 'shoulder' has its lower limit 1 above its upper limit -1" in capsys.readouterr().err


def test_the_same_arm_with_its_mass_and_limits_checks_and_runs(tmp_path, capsys):
    spec = spec_for(tmp_path, ARM.format(upper=MASSIVE, lower=-2, upper_limit=2))
    assert main(["check", str(spec)]) == 0
    assert main(["run", str(spec), "--duration", "0.2", "--json", "--no-progress"]) == 0


def test_zero_limits_in_a_file_are_read_as_none_with_a_warning_and_it_runs(tmp_path, capsys):
    """example-robot-data's double pendulum gives velocity and effort limits of 0 (and a zero-width
    range): ``check`` warns at the robot line, ``robot`` shows no limit, ``run`` runs (MuJoCo refused
    the actuator's [0, 0] control range before)."""
    urdf = robots_dir() / "double_pendulum_description" / "urdf" / "double_pendulum.urdf"
    spec = tmp_path / "dp.stack"
    spec.write_text(f'robot urdf "{urdf}"\ncontrol velocity, dt 10 ms\n'
                    "reference goal = joint_posture(q [0.5, 0.5] rad)\n"
                    "level velocity_limits(max 2 rad/s)\nlevel posture(goal, gain 1 /s)\n")
    assert main(["check", str(spec)]) == 0
    err = capsys.readouterr().err
    assert "dp.stack:1:1: warning:" in err and "joint 'joint1' has a velocity limit of 0 rad/s" in err
    assert "an effort limit of 0 N m" in err
    assert main(["robot", str(urdf)]) == 0
    assert "|v| ≤ inf, |τ| ≤ inf" in capsys.readouterr().out
    assert main(["run", str(spec), "--duration", "0.2", "--json", "--no-progress"]) == 0
    assert "Traceback" not in capsys.readouterr().err


def _with_antenna(mass: float) -> str:
    """The two-link arm with a fixed 'antenna' on its lower link whose inertia has a negative principal
    moment (ixy larger than sqrt(ixx iyy), as TIAGo's antennas in example-robot-data)."""
    antenna = (f'<link name="antenna"><inertial><mass value="{mass}"/><inertia ixx="2.4e-8" ixy="6.1e-8" ixz="0" '
               'iyy="2.8e-8" iyz="0" izz="3.8e-8"/></inertial></link>\n'
               '  <joint name="antenna_mount" type="fixed"><parent link="lower"/><child link="antenna"/>'
               '<origin xyz="0.2 0 0"/></joint>\n</robot>')
    return ARM.format(upper=MASSIVE, lower=-2, upper_limit=2).replace("</robot>", antenna)


def test_a_massless_decoration_with_an_impossible_inertia_is_repaired_for_the_simulator(tmp_path, capsys, caplog):
    spec = spec_for(tmp_path, _with_antenna(1e-6))
    with caplog.at_level("WARNING", logger="lexstack.runtime"):
        assert main(["check", str(spec)]) == 0
    assert "(antenna) get the nearest it takes" in caplog.text
    assert main(["run", str(spec), "--duration", "0.2", "--json", "--no-progress"]) == 0
    assert "Traceback" not in capsys.readouterr().err


def test_a_heavy_link_with_an_impossible_inertia_is_refused_at_check(tmp_path, capsys):
    spec = spec_for(tmp_path, _with_antenna(0.5))
    assert main(["check", str(spec)]) == 1
    err = capsys.readouterr().err
    assert "arm.stack:1:1: error: the simulation cannot be built for robot 'arm': link 'antenna' (0.5 kg)" in err
    assert "zero or negative principal moment" in err and "Traceback" not in err
    assert main(["check", "--no-dry-run", str(spec)]) == 0          # only the dry run finds it


def test_a_moving_point_mass_is_refused_at_check_with_its_joint(tmp_path, capsys):
    """icub's links carry round-off (1e-20) off the diagonal of zero inertias: zeroed, a fixed one is a
    point mass MuJoCo takes, a moving one is refused by name."""
    point = ('<inertial><mass value="2"/><inertia ixx="0" ixy="0" ixz="1.4e-20" iyy="0" iyz="0" izz="0"/>'
             '</inertial>')
    spec = spec_for(tmp_path, ARM.format(upper=point, lower=-2, upper_limit=2))
    assert main(["check", str(spec)]) == 1
    err = capsys.readouterr().err
    assert "link 'upper' (2 kg) moves on joint 'shoulder' with no rotational inertia" in err
