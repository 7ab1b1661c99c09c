"""MJCF robot files written the way others write them (tests/robots/: includes, a meshdir or an
assetdir, materials on every geom, default classes, a ``.mjcf`` suffix, their own actuators and
<option>): pinocchio and MuJoCo read the same model, the skin does not see the robot, the file's
options do not change the simulation, and check / run work from the CLI."""
from __future__ import annotations

import json
import logging
from pathlib import Path

import mujoco
import numpy as np
import pytest

from lexstack.compiler.mjcf import MjcfError, flat_mjcf_text, mjcf_spec
from lexstack.compiler.skin import primitive_surface
from lexstack.dsl.errors import SourceText
from lexstack.dsl.scenario import parse_scenario
from lexstack.runtime.cli import main
from lexstack.runtime.loading import prepare
from lexstack.runtime.skin_rays import SkinRays
from lexstack.runtime.world import build_world

ROBOTS = Path(__file__).parent / "robots"
WILD_ARM = ROBOTS / "wild_arm" / "wild_arm.xml"
WILD_ARM5 = ROBOTS / "wild_arm5" / "wild_arm5.mjcf"
STACKS = [ROBOTS / "wild_arm.stack", ROBOTS / "wild_arm5.stack"]


@pytest.mark.parametrize("stack", STACKS, ids=lambda p: p.stem)
def test_the_wild_files_check_and_run_from_the_cli(stack, capsys):
    assert main(["check", str(stack)]) == 0
    assert "Traceback" not in capsys.readouterr().err
    assert main(["run", str(stack), "--duration", "0.3", "--json", "--no-progress"]) == 0
    out, err = capsys.readouterr()
    summary = json.loads(out)
    assert "Traceback" not in err
    assert summary["fallback_ticks"] == 0 and summary["solver_failures"] == 0


@pytest.mark.parametrize("path", [WILD_ARM, WILD_ARM5], ids=lambda p: p.name)
def test_lexstack_robot_reads_the_files(path, capsys):
    assert main(["robot", str(path), "--json"]) == 0
    described = json.loads(capsys.readouterr().out)
    assert described["base"] == "fixed" and len(described["joints"]) >= 3


@pytest.mark.parametrize("stack", STACKS, ids=lambda p: p.stem)
def test_pinocchio_and_mujoco_read_the_same_masses(stack):
    """Also for wild_arm5's link a2, whose inertia MuJoCo derives from its mesh and density."""
    _, _, robot, compiled = prepare(str(stack), None, (), False)
    world = build_world(robot, compiled, None)
    m = world.model
    compared = 0
    for jid in range(1, robot.model.njoints):
        link = robot.body_frame_of_joint_child()[jid]
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, link)
        subtree = float(m.body_subtreemass[bid])
        pin_subtree = sum(robot.model.inertias[j].mass for j in range(jid, robot.model.njoints)
                          if jid in _ancestors(robot.model, j))
        assert subtree == pytest.approx(pin_subtree, rel=1e-9), link
        compared += 1
    assert compared == robot.model.njoints - 1


def _ancestors(model, j: int) -> set[int]:
    out = set()
    while j > 0:
        out.add(j)
        j = model.parents[j]
    return out


def _world(stack: Path):
    _, _, robot, compiled = prepare(str(stack), None, (), False)
    return robot, compiled, build_world(robot, compiled, None)


def test_with_no_obstacle_every_reading_on_the_material_arm_is_at_its_range():
    """The arm's geoms all have materials (through default classes). Making them transparent through
    their rgba — what the simulator did before — leaves them visible to MuJoCo's rays, which take a
    geom's material's colour: in the file's own model, so made transparent, the cells see the robot.
    In lexstack's scene, both the rangefinders and the skin's own casts read nothing, in any pose."""
    robot, compiled, world = _world(STACKS[0])
    raw = mjcf_spec(WILD_ARM).compile()
    raw.geom_rgba[:, 3] = 0.0                             # the old way: transparent by rgba alone
    raw_data = mujoco.MjData(raw)
    raw_rays = SkinRays(raw, compiled.cells, robot_bodies=())   # no exclusion: what MuJoCo's rays see
    rng = np.random.default_rng(7)
    lo, hi = robot.position_limits()
    self_hits = 0
    for _ in range(12):
        q = robot.configuration(rng.uniform(lo, hi))
        world.set_state(q)
        for joint, value in zip(robot.joints, q):
            raw_data.qpos[raw.joint(joint).qposadr[0]] = value
        mujoco.mj_forward(raw, raw_data)
        for group in compiled.cells:
            sensed = world.read_skin(group)
            assert np.all(sensed == -1.0), (group, sensed[sensed >= 0])
            assert np.all(world.skin.read(world.data, group) == -1.0)
            self_hits += int((raw_rays.read(raw_data, group) >= 0).sum())
    assert self_hits > 0, "the test arm no longer shows the trap: its cells see no robot geom without exclusion"


def test_the_rangefinders_and_the_skins_own_casts_agree():
    """The UR5 skin stack in ur5-test2 (a ball by the upper arm): at random poses the simulator's
    rangefinders and SkinRays' casts give the same readings, some of them hits."""
    from lexstack.dsl.scenario import load_scenario
    spec_path = Path(__file__).parents[1] / "specs" / "ur5_skin_full.stack.yaml"
    scenario = load_scenario(Path(__file__).parents[1] / "specs" / "scenarios" / "ur5-test2.yaml")
    _, _, robot, compiled = prepare(str(spec_path), None, (), False)
    world = build_world(robot, compiled, scenario)
    rng = np.random.default_rng(2)
    hits = 0
    for _ in range(20):
        world.set_state(robot.configuration(np.radians([0, -40, 60, -110, -90, 0]) + rng.normal(scale=0.4, size=6)))
        for group, cells in compiled.cells.items():
            a, b = world.read_skin(group), world.skin.read(world.data, group)
            # MuJoCo's rangefinder reports a hit just beyond its cutoff as the cutoff: nothing within range
            a = np.where(a >= np.array([c.range for c in cells]) - 1e-12, -1.0, a)
            np.testing.assert_allclose(a, b, atol=1e-9)
            hits += int((a >= 0).sum())
    assert hits > 0


def test_the_skin_reads_an_obstacle_at_its_distance():
    """The same rays do see what is not the robot: a sphere placed on a cell's normal is read at
    the distance from the cell to the sphere's surface."""
    robot, compiled, world = _world(STACKS[0])
    q = robot.configuration(np.array([0.3, 0.5, -0.7]))
    world.set_state(q)
    cell = compiled.cells["ring"][2]
    assert world.read_skin("ring")[cell.index] == -1.0
    world.skin.read(world.data, "ring")
    origins, directions, _ = world.skin.last["ring"]
    centre = origins[cell.index] + 0.12 * directions[cell.index, 0]          # on the cell's normal ray
    text = ("scenario: ball\nrobot: wild_arm\nduration: 1 s\nobstacles:\n"
            "  - sphere: {name: ball, position: \"[%.9f, %.9f, %.9f] m\", radius: 3 cm}\n" % tuple(centre))
    scenario = parse_scenario(SourceText("ball.yaml", text))
    near = build_world(robot, compiled, scenario)
    near.set_state(q)
    assert near.read_skin("ring")[cell.index] == pytest.approx(0.12 - 0.03, abs=2e-4)


def test_the_files_options_do_not_reach_the_simulation(caplog):
    with caplog.at_level(logging.WARNING, logger="lexstack.runtime"):
        _, _, world = _world(STACKS[0])
    assert "disables nativeccd" in caplog.text
    assert world.model.opt.disableflags == mujoco.MjModel.from_xml_string("<mujoco/>").opt.disableflags
    assert mjcf_spec(WILD_ARM).option.disableflags != 0          # the file does set it
    with caplog.at_level(logging.WARNING, logger="lexstack.runtime"):
        _, _, world5 = _world(STACKS[1])
    assert "o_margin=0.002" in caplog.text and "enables energy" in caplog.text
    assert world5.model.opt.o_margin == 0.0


def test_visual_geoms_of_a_file_collide_with_nothing():
    _, _, world = _world(STACKS[0])
    m = world.model
    visual = [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0 and m.geom_contype[g] == 0
              and m.geom_conaffinity[g] == 0 and not (m.geom(g).name or "").startswith("sole_")]
    assert len(visual) == 3, "the file's three visual geoms are gone"
    colliding = set(world.robot_geoms.tolist())
    assert not colliding.intersection(visual)
    assert len(colliding) == 4                                    # base, shoulder, upper arm, forearm


def test_an_include_that_is_missing_or_a_cycle_is_a_clear_error(tmp_path):
    (tmp_path / "a.xml").write_text('<mujoco><include file="b.xml"/></mujoco>')
    with pytest.raises(MjcfError, match="included file 'b.xml' not found"):
        flat_mjcf_text(tmp_path / "a.xml")
    (tmp_path / "b.xml").write_text('<mujocoinclude><include file="b.xml"/></mujocoinclude>')
    with pytest.raises(MjcfError, match="nested more than"):
        flat_mjcf_text(tmp_path / "a.xml")
    (tmp_path / "c.mjcf").write_text('<mujoco><worldbody><body name="x"></worldbody></mujoco>')
    with pytest.raises(MjcfError, match=r"c\.mjcf:1:\d+: not well-formed"):
        flat_mjcf_text(tmp_path / "c.mjcf")


def test_a_broken_file_is_refused_by_check_with_its_name(tmp_path, capsys):
    (tmp_path / "arm.mjcf").write_text('<mujoco><include file="gone.xml"/></mujoco>')
    (tmp_path / "arm.stack").write_text('robot mjcf "arm.mjcf"\ncontrol velocity, dt 10 ms\n'
                                        "level velocity_limits(max 1 rad/s)\n")
    assert main(["check", str(tmp_path / "arm.stack")]) == 1
    err = capsys.readouterr().err
    assert "arm.stack:1:1: error" in err and "included file 'gone.xml' not found" in err
    assert "Traceback" not in err


@pytest.mark.parametrize("shape", ["box", "sphere", "cylinder", "capsule"])
def test_primitive_surfaces_lie_on_the_shape_and_face_outwards(shape):
    """The triangles link_cover samples for a primitive: every vertex on the analytic surface (a
    tessellation's vertices are on it), normals outwards, the area close to the shape's."""
    import coal
    g = {"box": coal.Box(0.2, 0.4, 0.6), "sphere": coal.Sphere(0.3), "cylinder": coal.Cylinder(0.1, 0.5),
         "capsule": coal.Capsule(0.1, 0.4)}[shape]
    V, F = primitive_surface(g)
    if shape == "box":
        half = np.array([0.1, 0.2, 0.3])
        on = np.isclose(np.abs(V), half).any(axis=1) & (np.abs(V) <= half + 1e-12).all(axis=1)
        area = 2 * (0.2 * 0.4 + 0.2 * 0.6 + 0.4 * 0.6)
    elif shape == "sphere":
        on = np.isclose(np.linalg.norm(V, axis=1), 0.3)
        area = 4 * np.pi * 0.09
    elif shape == "cylinder":
        r = np.linalg.norm(V[:, :2], axis=1)
        on = np.isclose(r, 0.1) & np.isclose(np.abs(V[:, 2]), 0.25)
        area = 2 * np.pi * 0.1 * 0.5 + 2 * np.pi * 0.01
    else:
        z = np.clip(V[:, 2], -0.2, 0.2)
        on = np.isclose(np.linalg.norm(V - np.column_stack([0 * z, 0 * z, z]), axis=1), 0.1)
        area = 2 * np.pi * 0.1 * 0.4 + 4 * np.pi * 0.01
    assert on.all()
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    cross = np.cross(b - a, c - a)
    assert (np.einsum("ij,ij->i", cross, (a + b + c) / 3) > 0).all()
    assert 0.5 * np.linalg.norm(cross, axis=1).sum() == pytest.approx(area, rel=0.04)
