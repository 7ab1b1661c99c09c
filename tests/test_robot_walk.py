"""Every robot of example-robot-data that has collision geometry (benchmarks/robot_walk.py finds
them): loaded as the robot line loads it and as the simulation loads it, each is either usable or
refused with a LexstackError naming what — never another exception. The full walk (a generic spec
per robot through check, compile and run) is the slow test below and docs/robots.md's table."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from lexstack.compiler.robots import load_robot, robot_file_problems, robots_dir
from lexstack.dsl.errors import LexstackError
from lexstack.runtime.world import check_robot_scene

from conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
import robot_walk  # noqa: E402  (benchmarks/ is not a package)

ROBOTS, SKIPPED = robot_walk.discover(robots_dir())
#: robots the walk must find usable (a change that loses one of them is a regression)
MUST_LOAD = {"ur5_robot", "panda", "talos_reduced", "solo12", "tiago", "go1", "kinova", "baxter", "xarm7", "z1",
             "g1_29dof_rev_1_0", "alex_nub_hands", "simple_humanoid"}


def test_the_walk_finds_the_package_robots():
    names = {r.name for r in ROBOTS}
    assert len(ROBOTS) >= 60 and MUST_LOAD <= names, MUST_LOAD - names


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda r: r.name)
def test_each_robot_loads_or_is_refused_by_name(robot):
    """Any exception but a LexstackError fails the test; the robots of MUST_LOAD must load."""
    try:
        model = load_robot(urdf=robot.urdf, srdf=robot.srdf, floating=robot.base == "floating")
        errors, _ = robot_file_problems(model)
        refused = errors[0] if errors else None
        if refused is None:
            check_robot_scene(model)
    except LexstackError as exc:
        refused = str(exc)
    if robot.name in MUST_LOAD:
        assert refused is None, f"{robot.name} refused: {refused}"
    else:
        assert refused is None or f"'{robot.name}'" in refused or "link '" in refused or "joint '" in refused, \
            refused                                    # a refusal names the robot, a link or a joint


@pytest.mark.slow
def test_the_full_walk_has_no_traceback(tmp_path):
    """benchmarks/robot_walk.py over the whole package: robot, check, compile, run 0 s and 0.1 s per
    robot (about 10 minutes)."""
    out = tmp_path / "walk.json"
    proc = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "robot_walk.py"), "--json", str(out)],
                          capture_output=True, text=True, timeout=3600)
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    results = json.loads(out.read_text())
    tracebacks = [(r["name"], step) for r in results["robots"] for step, s in r["steps"].items()
                  if s and s.get("status") == "traceback"]
    assert not tracebacks, tracebacks
