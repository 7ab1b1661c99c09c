"""Chance-constrained capture-point rows: the true CoM passes a row with probability ≤ risk.

The oracle samples what the bound assumes — each uncertain link's mass uniform in ±X around
the controller's model and its CoM uniform in the ±Y box, independently per link — and
computes the CoM with pinocchio's joint placements (not the compiler's forward kinematics).
The empirical rate of B_i c_xy beyond the row's bound must not be significantly above the
risk (one-sided Clopper–Pearson, 99 %). The same samples put the CoM beyond the nominal CoM's
row about half the time, so the sampler does see violations when a bound is too tight.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from scipy.stats import beta

from lexstack.compiler.inputs import TickInputs
from lexstack.compiler.resolve import moving_links, resolve
from lexstack.compiler.stack import compile_spec
from lexstack.dsl import load_spec, parse_spec
from lexstack.dsl.errors import SourceText, SpecError

from conftest import SPECS

_cache: dict = {}
RISK = 0.01


def stacks():
    if not _cache:
        spec = load_spec(SPECS / "talos_robust.stack.yaml")
        robot = resolve(spec)

        def variant(mass, com, **cp):
            polys = tuple(dataclasses.replace(p, mass=mass, com=com) for p in spec.uncertainties)
            levels = tuple(dataclasses.replace(lv, tasks=tuple(
                dataclasses.replace(t, **cp) if t.KIND == "capture_point" else t for t in lv.tasks))
                for lv in spec.levels)
            return compile_spec(dataclasses.replace(spec, levels=levels, uncertainties=polys), robot)
        out = {}
        for errors in ((0.1, 0.01), (0.25, 0.04)):
            out[("chance",) + errors] = variant(*errors, robust=(), chance=("links",), risk=RISK)
            out[("robust",) + errors] = variant(*errors)
        _cache.update(robot=robot, stacks=out)
    return _cache


def controller_model(robot, seed):
    rng = np.random.default_rng(seed)
    model = robot.model.copy()
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        scale = 1.0 + rng.uniform(-0.2, 0.2)
        model.inertias[j] = pin.Inertia(inertia.mass * scale, np.asarray(inertia.lever) + rng.uniform(-0.03, 0.03, 3),
                                        np.asarray(inertia.inertia) * scale)
    return model


def state(robot, seed):
    rng = np.random.default_rng(seed)
    q = robot.posture("half_sitting").copy()
    q[robot.base_nq:] += rng.normal(scale=0.3, size=robot.n_actuated)
    return q, rng.normal(scale=0.2, size=robot.nv)


def bound_of(compiled, robot, model, q, v):
    """(B, the row's bound on B_i c_xy) per finite edge: ub = b − B(α ċ + β) − bound."""
    ti = TickInputs(compiled, robot, model)
    ti.reset(q)
    values = ti.values(q, v, {}, {"initial": (q[7:], np.zeros(robot.n_actuated))}, {"target": (np.zeros(3), np.eye(3))})
    rows = compiled.evaluate(values)
    li, task = next((li, t) for li, lv in enumerate(compiled.levels) for t in lv.tasks if t.kind == "capture_point")
    ub = rows[li].ub[task.start:task.stop]
    B, b, z = values[f"{task.label}_B"], values[f"{task.label}_b"], float(np.ravel(values[f"{task.label}_z"])[0])
    data = model.createData()
    pin.computeAllTerms(model, data, q, v)
    c, J, dJv = data.com[0], data.Jcom, data.acom[0]
    omega = np.sqrt(9.81 / (c[2] - z))
    alpha, dt = compiled.dt + 1 / omega, compiled.dt
    rest = B @ (alpha * (J @ v)[:2] + (dt / omega) * dJv[:2])
    finite = np.isfinite(b)
    return B[finite], b[finite] - rest[finite] - ub[finite]


def sampled_coms(model, robot, q, mass, com, n, rng):
    """(n, 3) CoMs of models sampled around ``model``: per uncertain link, mass × U(1 ± mass), CoM + U(±com)³."""
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    uncertain = set(moving_links(robot).values())
    N, D = np.zeros((n, 3)), np.zeros(n)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        R, p = data.oMi[j].rotation, data.oMi[j].translation
        lever = np.asarray(inertia.lever)
        if j in uncertain:
            m = inertia.mass * (1 + rng.uniform(-mass, mass, n))
            levers = lever + rng.uniform(-com, com, (n, 3))
        else:
            m, levers = np.full(n, inertia.mass), np.tile(lever, (n, 1))
        N += m[:, None] * (p + levers @ R.T)
        D += m
    return N / D[:, None]


@pytest.mark.parametrize("errors", [(0.1, 0.01), (0.25, 0.04)])
def test_the_empirical_violation_rate_stays_within_the_risk(errors):
    c = stacks()
    robot = c["robot"]
    mass, com = errors
    rng = np.random.default_rng(7)
    hits = trials = nominal_hits = 0
    for seed in range(4):
        model = controller_model(robot, seed)
        q, v = state(robot, seed)
        B, bound = bound_of(c["stacks"][("chance",) + errors], robot, model, q, v)
        _, worst = bound_of(c["stacks"][("robust",) + errors], robot, model, q, v)
        nominal = B @ pin.centerOfMass(model, model.createData(), q)[:2]
        assert np.all(bound > nominal) and np.all(bound <= worst + 1e-12)   # between the nominal CoM and the worst case
        coms = sampled_coms(model, robot, q, mass, com, 5000, rng)
        proj = coms[:, :2] @ B.T                                         # (n, edges)
        hits += int((proj > bound).sum())
        nominal_hits += int((proj > nominal).sum())
        trials += proj.size
    lower = beta.ppf(0.01, hits, trials - hits + 1) if hits else 0.0
    assert lower <= RISK, (hits, trials)
    assert nominal_hits / trials > 0.3                                   # the sampler does find violations


def test_a_chance_row_needs_risk_and_excludes_robust():
    base = ("robot talos, base floating\ncontrol torque, dt 2 ms\n"
            "contact sole = sole(frame left_sole_link, corners [[10, 5, 0], [-10, 5, 0], [-10, -5, 0]] cm, mu 0.3)\n"
            "uncertainty links = polytope([\"*\"], mass 10 %, com 10 mm)\n"
            "level hard dynamics { equations_of_motion(sole) }\n")
    cases = {"capture_point(sole, chance links)": "chance needs risk",
             "capture_point(sole, chance links, robust links, risk 1 %)": "chance and robust exclude each other",
             "capture_point(sole, risk 1 %)": "risk applies to chance rows only",
             "capture_point(sole, chance links, risk 60 %)": "risk"}
    for task, phrase in cases.items():
        with pytest.raises(SpecError) as err:
            parse_spec(SourceText("cp.stack", base + f"level balance {{ {task} }}\n"), "stack")
        assert phrase in str(err.value) and "cp.stack:6:" in str(err.value)
