"""The robust bound over the whole capture point (``terms velocity`` and ``terms all``).

The predicted capture point of a model with inertial parameters φ is
ξ(φ) = c + (Δt + 1/ω) ċ + (Δt/ω) c̈, with c, ċ, c̈ the CoM, its velocity and its acceleration at
the commanded v̇, and ω = sqrt(g / (c_z − z)). Two oracles, neither sharing the compiler's code:

* sampled parameter sets (every link at a vertex of its polytope, inside it, or a mixture)
  around a controller model that itself carries errors, on random states, velocities and
  accelerations: pinocchio's ``centerOfMass`` on a model with those inertias gives the true ξ,
  which must not pass the bound that the compiled rows put on it;
* the exact maximum over the polytopes at both ends of the ω range, a linear-fractional program
  solved as an LP (Charnes–Cooper) with every vertex's point kinematics computed from
  pinocchio's local joint velocities and accelerations: the bound is above it, and not far.

The bound the rows put on B_i ξ: row ``A x ≤ ub`` at x = (v̇, f) means B_i ξ ≤ A x + b_i − ub;
the larger of the edge's two rows (the two ends of ω) bounds it, wherever the task's step rows
(|v̇ − v̇ of the last tick| ≤ accel_step, ``terms all``) hold.
"""
from __future__ import annotations

import dataclasses
import fnmatch
import itertools

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings, strategies as st

from lexstack.compiler.resolve import moving_links, resolve
from lexstack.compiler.stack import compile_spec
from lexstack.dsl import load_spec, parse_spec
from lexstack.dsl.errors import SourceText, SpecError

from conftest import SPECS
from capture_point_rows import capture_point_horizon, row_bounds, with_horizon
from inertia_oracle import max_ratio, sample_truth

GRAVITY = 9.81
_cache: dict = {}


def with_terms(spec, terms, mass=None, com=None):
    levels = tuple(dataclasses.replace(lv, tasks=tuple(
        dataclasses.replace(t, terms=terms) if t.KIND == "capture_point" else t for t in lv.tasks))
        for lv in spec.levels)
    polys = spec.uncertainties
    if mass is not None:
        polys = tuple(dataclasses.replace(p, mass=mass, com=com) for p in polys)
    return dataclasses.replace(spec, levels=levels, uncertainties=polys)


def setup():
    if not _cache:
        # terms all looks one control period ahead, as the bundled talos_robust_all and the sweep's
        # robust-all do (its accel_step reserve grows with the horizon: docs/balance.md)
        spec = with_horizon(load_spec(SPECS / "talos_robust.stack.yaml"), None)
        robot = resolve(spec)
        classic = dataclasses.replace(spec, levels=tuple(
            dataclasses.replace(lv, tasks=tuple(dataclasses.replace(t, robust=()) if t.KIND == "capture_point"
                                                else t for t in lv.tasks)) for lv in spec.levels), uncertainties=())
        stacks = {("classic", 0, 0): compile_spec(classic, robot)}
        for terms in ("velocity", "all"):
            for mass, com in ((0.1, 0.01), (0.25, 0.04), (0.0, 0.0)):
                stacks[(terms, mass, com)] = compile_spec(with_terms(spec, terms, mass, com), robot)
        _cache.update(spec=spec, robot=robot, stacks=stacks)
    return _cache


def controller_model(robot, seed: int, mass: float, com: float) -> pin.Model:
    rng = np.random.default_rng(seed)
    model = robot.model.copy()
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        scale = 1.0 + rng.uniform(-mass, mass)
        model.inertias[j] = pin.Inertia(inertia.mass * scale, np.asarray(inertia.lever) + rng.uniform(-com, com, 3),
                                        np.asarray(inertia.inertia) * scale)
    return model


def moving_state(robot, seed: int, speed: float):
    """Half sitting with every joint moved; generalized velocity of scale ``speed`` [rad/s] and
    acceleration of 10 × that [rad/s²] (both applied to the base too)."""
    rng = np.random.default_rng(seed)
    q = robot.posture("half_sitting").copy()
    for i, name in enumerate(robot.joints):
        scale = 0.4 if fnmatch.fnmatchcase(name, "arm_*") or name.startswith(("torso", "head")) else 0.1
        q[robot.base_nq + i] += rng.normal(scale=scale)
    q[:3] += rng.normal(scale=0.02, size=3)
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(scale=0.05, size=3))).coeffs()
    v = rng.normal(scale=speed, size=robot.nv)
    dv = rng.normal(scale=10 * speed, size=robot.nv)
    return q, v, dv


STEP = 30.0      # the default accel_step [rad/s²]


def true_capture_point(model, q, v, dv, z, dt, jacobian_model=None):
    """ξ of ``model`` at (q, v, v̇) (pinocchio); with ``jacobian_model``, the J v̇ part of c̈ is that
    model's instead (what ``terms velocity`` assumes)."""
    data = model.createData()
    pin.centerOfMass(model, data, q, v, dv)
    c, vc, ac = data.com[0].copy(), data.vcom[0].copy(), data.acom[0].copy()
    if jacobian_model is not None:
        pin.centerOfMass(model, data, q, v, np.zeros_like(dv))
        drift = data.acom[0].copy()
        other = jacobian_model.createData()
        J = pin.jacobianCenterOfMass(jacobian_model, other, q)
        ac = drift + J @ dv
    s = np.sqrt((c[2] - z) / GRAVITY)
    return c + (dt + s) * vc + s * dt * ac


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), terms=st.sampled_from(["velocity", "all"]),
       errors=st.sampled_from([(0.1, 0.01), (0.25, 0.04)]), speed=st.sampled_from([0.05, 0.3, 1.0]),
       vertex_share=st.sampled_from([0.0, 0.5, 1.0]))
def test_no_parameter_set_in_the_polytopes_puts_the_capture_point_past_the_bound(seed, terms, errors, speed,
                                                                                 vertex_share):
    """25 examples × 40 parameter sets = 1,000 sampled models per run, vertices included."""
    c = setup()
    robot = c["robot"]
    mass, com = errors
    compiled = c["stacks"][(terms, mass, com)]
    ctrl = controller_model(robot, seed, 0.2, 0.03)
    q, v, dv = moving_state(robot, seed, speed)
    rng = np.random.default_rng(seed)
    # the last tick's v̇ anywhere within one accel_step of this one — at a corner of that box
    # too — or none (a first tick: then |v̇| ≤ accel_step)
    last_dv = (dv + rng.uniform(-STEP, STEP, dv.shape), dv + STEP * rng.choice([-1.0, 1.0], dv.shape), None)[seed % 3]
    if last_dv is None:
        dv = np.clip(dv, -STEP, STEP)
    B, z, bound, _ = row_bounds(compiled, robot, ctrl, q, v, dv, last_dv if terms == "all" else None)
    links = sorted(set(moving_links(robot).values()))
    dt = capture_point_horizon(c["spec"])
    for _ in range(40):
        truth = sample_truth(ctrl, links, rng, mass, com, vertex_share)
        xi = true_capture_point(truth, q, v, dv, z, dt, jacobian_model=ctrl if terms == "velocity" else None)
        assert np.all(B @ xi[:2] <= bound + 1e-9), (B @ xi[:2] - bound).max()


def test_terms_all_covers_the_jacobian_error_that_terms_velocity_leaves_out():
    """At large accelerations the uncertain CoM Jacobian matters: for each edge, every link put
    at the vertex that pushes its share of B_i ξ (at the commanded v̇) furthest out moves the true
    capture point past the ``terms velocity`` bound (which takes J v̇ from the controller's model),
    never past the ``terms all`` bound."""
    c = setup()
    robot = c["robot"]
    links = sorted(set(moving_links(robot).values()))
    mass, com = 0.25, 0.04
    corners = com * np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    escaped = 0
    for seed in range(3):
        ctrl = controller_model(robot, seed, 0.2, 0.03)
        q, v, dv = moving_state(robot, seed, 0.05)
        dv = dv * 400                       # v̇ of ~200 rad/s² scale, v small: the Jacobian term dominates
        compiled = c["stacks"][("all", mass, com)]
        last = dv + np.random.default_rng(seed).uniform(-STEP, STEP, dv.shape)
        B, z, all_bound, _ = row_bounds(compiled, robot, ctrl, q, v, dv, last)
        _, _, vel_bound, _ = row_bounds(c["stacks"][("velocity", mass, com)], robot, ctrl, q, v, dv)
        kin = [vertex_kinematics(ctrl, q, v, dv, {j: np.asarray(ctrl.inertias[j].lever) + d
                                                  for j in range(1, ctrl.njoints)}) for d in corners]
        s = np.sqrt((pin.centerOfMass(ctrl, ctrl.createData(), q)[2] - z) / GRAVITY)
        horizon = capture_point_horizon(c["spec"])
        k1, k2 = horizon + s, s * horizon
        for Bi in B:
            b3 = np.array([Bi[0], Bi[1], 0.0])
            t = b3 @ true_capture_point(ctrl, q, v, dv, z, horizon)
            truth = ctrl.copy()
            for j in links:
                inertia = ctrl.inertias[j]
                shares = [(m * (b3 @ (p + k1 * vp + k2 * ap) - t), m, d)
                          for m in (inertia.mass * (1 - mass), inertia.mass * (1 + mass))
                          for (p, vp, ap), d in ((k[j], d) for k, d in zip(kin, corners))]
                _, m, d = max(shares, key=lambda x: x[0])
                truth.inertias[j] = pin.Inertia(m, np.asarray(inertia.lever) + d, np.asarray(inertia.inertia))
            xi = true_capture_point(truth, q, v, dv, z, horizon)
            assert np.all(B @ xi[:2] <= all_bound + 1e-9)
            escaped += int(np.any(B @ xi[:2] > vel_bound + 1e-9))
    assert escaped > 0


def vertex_kinematics(model, q, v, dv, lever):
    """World position, velocity and classical acceleration of the point ``lever`` (joint frame) of
    every joint, from pinocchio's local spatial velocity and acceleration."""
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, dv)
    out = {}
    for j in range(1, model.njoints):
        M, vel, acc = data.oMi[j], data.v[j], data.a[j]
        w, al = vel.angular, acc.angular
        point = np.asarray(lever[j])
        vp = vel.linear + np.cross(w, point)
        ap = acc.linear + np.cross(al, point) + np.cross(w, vp)
        out[j] = (M.act(point), M.rotation @ vp, M.rotation @ ap)
    return out


def exact_maximum(model, robot, q, v, dv, Bi3, k1, k2, mass, com):
    """max over the polytopes around ``model`` of Bi·(c + k1 ċ + k2 c̈) (Charnes–Cooper LP)."""
    uncertain = set(moving_links(robot).values())
    corners = com * np.array(list(itertools.product((-1.0, 1.0), repeat=3))) if com > 0 else np.zeros((1, 3))
    cost, masses = [], []
    N0, D0 = 0.0, 0.0
    nominal = vertex_kinematics(model, q, v, dv, {j: model.inertias[j].lever for j in range(1, model.njoints)})
    per_corner = [vertex_kinematics(model, q, v, dv, {j: np.asarray(model.inertias[j].lever) + d
                                                      for j in range(1, model.njoints)}) for d in corners]
    for j in range(1, model.njoints):
        m = model.inertias[j].mass
        if j not in uncertain:
            p, vp, ap = nominal[j]
            N0 += m * Bi3 @ (p + k1 * vp + k2 * ap)
            D0 += m
            continue
        values, ms = [], []
        for mk in (m * (1 - mass), m * (1 + mass)):
            for kin in per_corner:
                p, vp, ap = kin[j]
                values.append(mk * Bi3 @ (p + k1 * vp + k2 * ap))
                ms.append(mk)
        cost.append(np.array(values))
        masses.append(np.array(ms))
    return max_ratio(cost, masses, N0, D0)


@pytest.mark.parametrize("errors", [(0.1, 0.01), (0.25, 0.04)])
@pytest.mark.parametrize("seed", [0, 1])
def test_the_bound_is_above_the_exact_maximum_and_close_to_it(errors, seed):
    c = setup()
    robot = c["robot"]
    mass, com = errors
    compiled = c["stacks"][("all", mass, com)]
    dt = capture_point_horizon(c["spec"])
    ctrl = controller_model(robot, 50 + seed, 0.2, 0.03)
    q, v, dv = moving_state(robot, seed, 0.3)
    last_dv = dv + np.random.default_rng(seed).normal(scale=0.3, size=dv.shape)
    B, z, bound, _ = row_bounds(compiled, robot, ctrl, q, v, dv, last_dv)
    # the CoM height range, then each end of s = 1/ω
    ez = np.array([0.0, 0.0, 1.0])
    cz_hi = exact_maximum(ctrl, robot, q, v, dv, ez, 0.0, 0.0, mass, com)
    cz_lo = -exact_maximum(ctrl, robot, q, v, dv, -ez, 0.0, 0.0, mass, com)
    exact = []
    for Bi in B:
        b3 = np.array([Bi[0], Bi[1], 0.0])
        ends = [exact_maximum(ctrl, robot, q, v, dv, b3, dt + s, s * dt, mass, com)
                for s in (np.sqrt((cz_lo - z) / GRAVITY), np.sqrt((cz_hi - z) / GRAVITY))]
        exact.append(max(ends))
    exact = np.array(exact)
    assert np.all(bound >= exact - 1e-9)
    # the bound's slack: the ω range, the ratio bound, and the accel_step reserve k2 Σ γ_k ρ
    # (0.18 mm per rad/s² of step at 10 %/10 mm, 0.69 at 25 %/40 mm; ρ = 30 rad/s²): measured
    # up to 5.8 mm and 24 mm on these states
    assert np.all(bound - exact <= (7e-3 if mass < 0.2 else 2.7e-2)), (bound - exact).max()


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), terms=st.sampled_from(["velocity", "all"]))
def test_zero_uncertainty_gives_the_classic_rows(seed, terms):
    """Both ends of ω are the nominal one, so each edge's two rows are the classic row; the
    auxiliary bounds have zero weight in them."""
    c = setup()
    robot = c["robot"]
    q, v, dv = moving_state(robot, seed, 0.3)
    zero = c["stacks"][(terms, 0.0, 0.0)]
    classic = c["stacks"][("classic", 0, 0)]
    last = dv + np.random.default_rng(seed).uniform(-STEP, STEP, dv.shape) if terms == "all" else None
    _, _, _, (A0, ub0, E) = row_bounds(zero, robot, robot.model, q, v, dv, last)
    _, _, _, (A1, ub1, _) = row_bounds(classic, robot, robot.model, q, v, dv)
    finite = np.isfinite(ub1)
    for k in (0, 1):
        np.testing.assert_allclose(A0[k * E:(k + 1) * E], A1, atol=1e-12)
        np.testing.assert_allclose(ub0[k * E:(k + 1) * E][finite], ub1[finite], atol=1e-9)


def test_terms_all_adds_one_step_row_per_velocity_component_and_no_variables():
    c = setup()
    robot = c["robot"]
    full, velocity = c["stacks"][("all", 0.1, 0.01)], c["stacks"][("velocity", 0.1, 0.01)]
    assert full.n == velocity.n == c["stacks"][("classic", 0, 0)].n
    rows = {lv.name: lv.n_rows for lv in full.levels}["balance"]
    assert rows == {lv.name: lv.n_rows for lv in velocity.levels}["balance"] + robot.nv


def test_terms_without_robust_is_an_error_at_terms():
    text = ("robot talos, base floating\ncontrol torque, dt 2 ms\n"
            "contact sole = sole(frame left_sole_link, corners [[10, 5, 0], [-10, 5, 0], [-10, -5, 0]] cm, mu 0.3)\n"
            "level hard dynamics { equations_of_motion(sole) }\n"
            "level balance { capture_point(sole, terms all) }\n")
    with pytest.raises(SpecError) as err:
        parse_spec(SourceText("cp.stack", text), "stack")
    message = str(err.value)
    assert "terms all needs robust" in message and "cp.stack:5:" in message
