"""The robust capture-point bound is centred on the model the controller believes.

The oracle does not share the compiler's code: for every support-polygon edge it solves,
with scipy's LP solver, the exact maximum of B_i c_xy(φ) over the convex hull of every
uncertain link's vertices (m (1 ± X), ĉ + δ) around the *controller's* masses m and CoMs ĉ —
a linear-fractional program, made linear by the Charnes–Cooper substitution — with link
placements from pinocchio. The stacks are compiled once with the nominal robot, as a sweep
does, and the controller's model carries known errors only at run time.
"""
from __future__ import annotations

import dataclasses
import fnmatch
import itertools

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

from lexstack.compiler.inputs import TickInputs
from lexstack.compiler.resolve import moving_links, resolve
from lexstack.compiler.stack import ModelMismatchError, compile_spec
from lexstack.dsl import load_spec, parse_spec
from lexstack.dsl.errors import SourceText

from capture_point_rows import polygon_at
from conftest import SPECS
from inertia_oracle import max_ratio, sample_truth

_cache: dict = {}


def _setup():
    if not _cache:
        spec = load_spec(SPECS / "talos_robust.stack.yaml")
        robot = resolve(spec)
        wide = dataclasses.replace(spec, uncertainties=tuple(dataclasses.replace(p, mass=0.25, com=0.04)
                                                             for p in spec.uncertainties))
        classic = dataclasses.replace(spec, levels=tuple(
            dataclasses.replace(lv, tasks=tuple(dataclasses.replace(t, robust=()) if t.KIND == "capture_point"
                                                else t for t in lv.tasks)) for lv in spec.levels), uncertainties=())
        _cache.update(robot=robot, spec=spec, classic=compile_spec(classic, robot),
                      robust={(0.1, 0.01): compile_spec(spec, robot), (0.25, 0.04): compile_spec(wide, robot)})
    return _cache


def controller_model(robot, seed: int, mass: float, com_shift) -> pin.Model:
    """The nominal model with every body's mass scaled by a uniform factor in ±``mass`` and its CoM
    moved by ``com_shift`` (3,) [m, body frame] — or by uniform offsets of that size when a float."""
    rng = np.random.default_rng(seed)
    model = robot.model.copy()
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        scale = 1.0 + rng.uniform(-mass, mass)
        shift = np.asarray(com_shift) if not np.isscalar(com_shift) else rng.uniform(-com_shift, com_shift, 3)
        model.inertias[j] = pin.Inertia(inertia.mass * scale, np.asarray(inertia.lever) + shift,
                                        np.asarray(inertia.inertia) * scale)
    return model


def flat_state(robot, seed: int):
    """Both soles flat on the floor (half sitting), upper body and head moved at random."""
    rng = np.random.default_rng(seed)
    q = robot.posture("half_sitting").copy()
    for i, name in enumerate(robot.joints):
        if fnmatch.fnmatchcase(name, "arm_*") or fnmatch.fnmatchcase(name, "torso_*") or name.startswith("head"):
            q[robot.base_nq + i] += rng.normal(scale=0.4)
    v = rng.normal(scale=0.2, size=robot.nv)
    return q, v


def bound_rows(compiled, robot, model, q, v):
    """(B (E×2), robust ub, classic ub) of the capture-point task for the given controller model."""
    out = []
    for stack in (compiled, _setup()["classic"]):
        ti = TickInputs(stack, robot, model)
        ti.reset(q)
        data = model.createData()
        pin.framesForwardKinematics(model, data, q)
        target = data.oMf[robot.frame_id("gripper_right_base_link")].translation + 0.1
        values = ti.values(q, v, {}, {"initial": (q[7:], np.zeros(robot.n_actuated))}, {"target": (target, np.eye(3))})
        rows = stack.evaluate(values)
        for li, lv in enumerate(stack.levels):
            for t in lv.tasks:
                if t.kind == "capture_point":
                    out.append((polygon_at(stack, model, q, t.label)[0], rows[li].ub[t.start:t.stop].copy()))
    (B, ub_robust), (_, ub_classic) = out
    return B, ub_robust, ub_classic


def compiled_max(compiled, robot, model, q, v):
    """The compiled stack's upper bound of max B_i c_xy per edge (finite edges only), read from
    its rows: robust ub = classic ub + B c_controller − bound."""
    B, ub_r, ub_c = bound_rows(compiled, robot, model, q, v)
    data = model.createData()
    c_ctrl = pin.centerOfMass(model, data, q)
    finite = np.isfinite(ub_c)
    return B[finite], ub_c[finite] - ub_r[finite] + B[finite] @ c_ctrl[:2]


def link_vertices(robot, model, q, mass: float, com: float):
    """Per uncertain joint, the world CoM points (k, 3) and masses (k,) of its polytope vertices
    around ``model``; and the certain links' (Σ m p, Σ m)."""
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    uncertain = set(moving_links(robot).values())
    corners = com * np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    verts, N0, D0 = [], np.zeros(3), 0.0
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        m, lever = inertia.mass, np.asarray(inertia.lever)
        if j not in uncertain:
            N0 += m * data.oMi[j].act(lever)
            D0 += m
            continue
        pts, ms = [], []
        for mk in (m * (1 - mass), m * (1 + mass)):
            for d in corners:
                pts.append(data.oMi[j].act(lever + d))
                ms.append(mk)
        verts.append((np.array(pts), np.array(ms)))
    return verts, N0, D0


def exact_max(Bi: np.ndarray, verts, N0, D0) -> float:
    """max over the hull of the vertices of Bi·N/D (Charnes–Cooper LP)."""
    b3 = np.array([Bi[0], Bi[1], 0.0])
    return max_ratio([ms * (pts @ b3) for pts, ms in verts], [ms for _, ms in verts], float(b3 @ N0), D0)


@pytest.mark.parametrize("errors", [(0.1, 0.01), (0.25, 0.04)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bound_equals_the_exact_maximum_around_the_controllers_model(errors, seed):
    c = _setup()
    robot = c["robot"]
    mass, com = errors
    model = controller_model(robot, 100 + seed, 0.2, 0.04)
    q, v = flat_state(robot, seed)
    B, bound = compiled_max(c["robust"][errors], robot, model, q, v)
    verts, N0, D0 = link_vertices(robot, model, q, mass, com)
    exact = np.array([exact_max(Bi, verts, N0, D0) for Bi in B])
    assert np.all(bound >= exact - 1e-9)                     # sound
    assert np.all(bound - exact <= 5e-4)                     # and tight: within 0.5 mm


def test_a_shifted_controller_model_moves_the_bound_with_it():
    """Every link CoM +40 mm along its x axis in the controller's model: the bound follows the
    controller's model, and is far from the maximum around the nominal (true) model."""
    c = _setup()
    robot = c["robot"]
    compiled = c["robust"][(0.1, 0.01)]
    q, v = flat_state(robot, 7)
    shifted = controller_model(robot, 7, 0.0, np.array([0.04, 0.0, 0.0]))
    B, bound = compiled_max(compiled, robot, shifted, q, v)
    around_shifted = np.array([exact_max(Bi, *link_vertices(robot, shifted, q, 0.1, 0.01)) for Bi in B])
    around_nominal = np.array([exact_max(Bi, *link_vertices(robot, robot.model, q, 0.1, 0.01)) for Bi in B])
    np.testing.assert_allclose(bound, around_shifted, atol=5e-4)
    assert np.max(np.abs(bound - around_nominal)) > 0.01      # the test can tell the two apart


@settings(max_examples=20)
@given(seed=st.integers(0, 2**31 - 1), vertex_share=st.sampled_from([0.0, 0.5, 1.0]))
def test_no_parameter_set_in_the_polytope_exceeds_the_bound(seed, vertex_share):
    """Sampled parameter sets around the controller's model — pure vertices (every link at one
    of its 16 vertices), interior points, and mixtures — put the true CoM (pinocchio, on a model
    with those inertias) inside the bound."""
    c = _setup()
    robot = c["robot"]
    mass, com = 0.25, 0.04
    compiled = c["robust"][(mass, com)]
    ctrl = controller_model(robot, seed, 0.2, 0.04)
    q, v = flat_state(robot, seed)
    B, bound = compiled_max(compiled, robot, ctrl, q, v)
    uncertain = set(moving_links(robot).values())
    rng = np.random.default_rng(seed)
    for _ in range(25):
        truth = sample_truth(ctrl, sorted(uncertain), rng, mass, com, vertex_share)
        c_true = pin.centerOfMass(truth, truth.createData(), q)
        assert np.all(B @ c_true[:2] <= bound + 1e-9)


def test_a_stack_that_baked_inertias_refuses_another_controller_model():
    text = "robot ur5\ncontrol velocity, dt 10 ms\nlevel expr(com[0] in [-5 cm, 5 cm], gain 1 /s)\n"
    spec = parse_spec(SourceText("com.stack", text), "stack")
    robot = resolve(spec)
    compiled = compile_spec(spec, robot)
    assert compiled.inertia_tasks
    TickInputs(compiled, robot, robot.model)                  # the model it was compiled with: fine
    with pytest.raises(ModelMismatchError, match="compile the stack for that model"):
        TickInputs(compiled, robot, controller_model(robot, 0, 0.1, 0.01))


def test_the_robust_stack_takes_any_controller_model():
    c = _setup()
    assert c["robust"][(0.1, 0.01)].inertia_tasks == ()
    TickInputs(c["robust"][(0.1, 0.01)], c["robot"], controller_model(c["robot"], 0, 0.1, 0.01))


def test_a_saved_robust_stack_loads_with_the_same_inputs_and_rows(tmp_path):
    from lexstack.compiler.stack import CompiledStack
    c = _setup()
    robot, compiled = c["robot"], c["robust"][(0.1, 0.01)]
    compiled.save(tmp_path / "robust")
    loaded = CompiledStack.load(tmp_path / "robust")
    assert [p.input for p in loaded.params] == [p.input for p in compiled.params]
    assert (loaded.model_hash, loaded.inertia_tasks) == (compiled.model_hash, compiled.inertia_tasks)
    model = controller_model(robot, 3, 0.2, 0.04)
    q, v = flat_state(robot, 3)
    a = bound_rows(compiled, robot, model, q, v)
    b = bound_rows(loaded, robot, model, q, v)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
