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
import itertools

import numpy as np
import pinocchio as pin
import pytest
from scipy.stats import beta

from lexstack.compiler.inputs import TickInputs
from lexstack.compiler.resolve import moving_links, resolve
from lexstack.compiler.stack import compile_spec
from lexstack.dsl import load_spec, parse_spec
from lexstack.dsl.errors import SourceText, SpecError

from capture_point_rows import capture_point_horizon, polygon_at, row_bounds, with_horizon
from conftest import SPECS

_cache: dict = {}
RISK = 0.01


def variant(spec, robot, mass, com, **capture_point):
    """``spec`` compiled with its polytopes at ±mass, ±com and its capture-point task changed."""
    polys = tuple(dataclasses.replace(p, mass=mass, com=com) for p in spec.uncertainties)
    levels = tuple(dataclasses.replace(lv, tasks=tuple(
        dataclasses.replace(t, **capture_point) if t.KIND == "capture_point" else t for t in lv.tasks))
        for lv in spec.levels)
    return compile_spec(dataclasses.replace(spec, levels=levels, uncertainties=polys), robot)


def stacks():
    if not _cache:
        spec = load_spec(SPECS / "talos_robust.stack.yaml")
        robot = resolve(spec)
        out = {}
        for errors in ((0.1, 0.01), (0.25, 0.04)):
            out[("chance",) + errors] = variant(spec, robot, *errors, robust=(), chance=("links",), risk=RISK)
            out[("robust",) + errors] = variant(spec, robot, *errors)
        _cache.update(spec=spec, robot=robot, stacks=out)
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


def bound_of(compiled, robot, model, q, v, horizon):
    """(B, the row's bound on B_i c_xy) per finite edge: ub = b − B(α ċ + β) − bound; ``horizon``
    [s] the capture point's Δt."""
    ti = TickInputs(compiled, robot, model)
    ti.reset(q)
    values = ti.values(q, v, {}, {"initial": (q[7:], np.zeros(robot.n_actuated))}, {"target": (np.zeros(3), np.eye(3))})
    rows = compiled.evaluate(values)
    li, task = next((li, t) for li, lv in enumerate(compiled.levels) for t in lv.tasks if t.kind == "capture_point")
    ub = rows[li].ub[task.start:task.stop]
    B, b, z = polygon_at(compiled, model, q, task.label)
    data = model.createData()
    pin.computeAllTerms(model, data, q, v)
    c, J, dJv = data.com[0], data.Jcom, data.acom[0]
    omega = np.sqrt(9.81 / (c[2] - z))
    alpha, dt = horizon + 1 / omega, horizon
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


def assert_within_risk(hits: int, trials: int, nominal_hits: int) -> None:
    """The violation rate is not significantly above RISK (one-sided Clopper–Pearson, 99 %), and
    the sampler does find violations of the nominal row."""
    lower = beta.ppf(0.01, hits, trials - hits + 1) if hits else 0.0
    assert lower <= RISK, (hits, trials)
    assert nominal_hits / trials > 0.3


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
        horizon = capture_point_horizon(c["spec"])
        B, bound = bound_of(c["stacks"][("chance",) + errors], robot, model, q, v, horizon)
        _, worst = bound_of(c["stacks"][("robust",) + errors], robot, model, q, v, horizon)
        nominal = B @ pin.centerOfMass(model, model.createData(), q)[:2]
        assert np.all(bound > nominal) and np.all(bound <= worst + 1e-12)   # between the nominal CoM and the worst case
        coms = sampled_coms(model, robot, q, mass, com, 5000, rng)
        proj = coms[:, :2] @ B.T                                         # (n, edges)
        hits += int((proj > bound).sum())
        nominal_hits += int((proj > nominal).sum())
        trials += proj.size
    assert_within_risk(hits, trials, nominal_hits)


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


# -- over the whole capture point (chance with terms all) ---------------------------------------
GRAVITY = 9.81
#: the 8 corners of the unit box
CORNERS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
#: accel_step of the test stacks [rad/s²]: small, so that the worst-case reserve for the Jacobian's
#: error on v̇ − v̇_last (a constant of the rows, up to 21 mm at the default 30 rad/s²) does not
#: hide the chance part of the bound
STEP = 1e-3


def stacks_all():
    c = stacks()
    if "all" not in c:
        # over the whole capture point: one control period ahead, as the bundled talos_chance
        spec, robot = with_horizon(c["spec"], None), c["robot"]
        c["spec_all"] = spec
        out = {}
        for errors in ((0.1, 0.01), (0.25, 0.04), (0.0, 0.0)):
            out[("chance",) + errors] = variant(spec, robot, *errors, robust=(), chance=("links",), risk=RISK,
                                                terms="all", accel_step=STEP)
            out[("robust",) + errors] = variant(spec, robot, *errors, terms="all", accel_step=STEP)
        out["classic"] = variant(spec, robot, 0.0, 0.0, robust=())
        c["all"] = out
    return c


def moving_state(robot, seed):
    """Half sitting with the arms, torso and head moved, the base tilted a little; velocities of
    0.3 rad/s scale and accelerations of 3 rad/s² scale (the base's too)."""
    rng = np.random.default_rng(seed)
    q = robot.posture("half_sitting").copy()
    for i, name in enumerate(robot.joints):
        q[robot.base_nq + i] += rng.normal(scale=0.1 if name.startswith("leg") else 0.4)
    q[:3] += rng.normal(scale=0.02, size=3)
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(scale=0.05, size=3))).coeffs()
    return q, rng.normal(scale=0.3, size=robot.nv), rng.normal(scale=3.0, size=robot.nv)


def sampled_capture_points(model, robot, q, v, dv, z, dt, mass, com, n, rng, law="uniform"):
    """(n, 3) predicted capture points ξ = c + (Δt + s) ċ + s Δt c̈, s = sqrt((c_z − z)/g), of models
    sampled around ``model`` as in :func:`sampled_coms` (law ``vertex``: every link at a random
    vertex of its box, the extreme zero-mean law inside the polytope, which only ``law any`` covers).
    A link's CoM point kinematics are affine in its lever ℓ (joint frame): position M ℓ, velocity
    R (v + ω × ℓ), acceleration R (a + α × ℓ + ω × (v + ω × ℓ)) from pinocchio's local spatial
    velocity and acceleration."""
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, dv)
    uncertain = set(moving_links(robot).values())
    N = np.zeros((3, n, 3))          # mass-weighted position, velocity, acceleration
    D = np.zeros(n)
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        lever = np.asarray(inertia.lever)
        if j in uncertain and law == "vertex":
            m = inertia.mass * (1 + mass * rng.choice([-1.0, 1.0], n))
            levers = lever + com * CORNERS[rng.integers(0, 8, n)]
        elif j in uncertain:
            m = inertia.mass * (1 + rng.uniform(-mass, mass, n))
            levers = lever + rng.uniform(-com, com, (n, 3))
        else:
            m, levers = np.full(n, inertia.mass), np.tile(lever, (n, 1))
        M, vel, acc = data.oMi[j], data.v[j], data.a[j]
        w, al, R = vel.angular, acc.angular, M.rotation
        vp = vel.linear + np.cross(w, levers)
        ap = acc.linear + np.cross(al, levers) + np.cross(w, vp)
        for k, f in enumerate((M.translation + levers @ R.T, vp @ R.T, ap @ R.T)):
            N[k] += m[:, None] * f
        D += m
    c, cd, cdd = (N[k] / D[:, None] for k in range(3))
    s = np.sqrt((c[:, 2:3] - z) / GRAVITY)
    return c + (dt + s) * cd + s * dt * cdd


def test_the_capture_point_oracle_agrees_with_pinocchio():
    robot = stacks()["robot"]
    model = controller_model(robot, 3)
    q, v, dv = moving_state(robot, 3)
    xi = sampled_capture_points(model, robot, q, v, dv, 0.0, 0.002, 0.0, 0.0, 1, np.random.default_rng(0))[0]
    data = model.createData()
    pin.centerOfMass(model, data, q, v, dv)
    s = np.sqrt(data.com[0][2] / GRAVITY)
    np.testing.assert_allclose(xi, data.com[0] + (0.002 + s) * data.vcom[0] + s * 0.002 * data.acom[0], atol=1e-12)


@pytest.mark.parametrize("errors", [(0.1, 0.01), (0.25, 0.04)])
def test_the_whole_capture_point_passes_a_chance_edge_within_the_risk(errors):
    """``chance`` with ``terms all``: the true predicted capture point (CoM, velocity, acceleration
    at the commanded v̇ and ω, all of the sampled model) passes an edge's rows with probability
    ≤ risk, on moving states with the last tick's v̇ anywhere in the step box or at its corners."""
    c = stacks_all()
    robot = c["robot"]
    mass, com = errors
    rng = np.random.default_rng(11)
    hits = trials = nominal_hits = 0
    for seed in range(4):
        model = controller_model(robot, seed)
        q, v, dv = moving_state(robot, seed)
        last_dv = dv + (STEP * rng.choice([-1.0, 1.0], dv.shape) if seed % 2 else rng.uniform(-STEP, STEP, dv.shape))
        # the bound holds for the last tick's v̇ anywhere within the step box, corners included
        B, z, bound, _ = row_bounds(c["all"][("chance",) + errors], robot, model, q, v, dv, last_dv)
        _, _, worst, _ = row_bounds(c["all"][("robust",) + errors], robot, model, q, v, dv, last_dv)
        _, _, nominal, _ = row_bounds(c["all"]["classic"], robot, model, q, v, dv, None)
        assert np.all(bound > nominal) and np.all(bound <= worst + 1e-12)
        xi = sampled_capture_points(model, robot, q, v, dv, z, capture_point_horizon(c["spec_all"]), mass, com, 5000,
                                    rng)
        proj = xi[:, :2] @ B.T                                            # (n, edges)
        hits += int((proj > bound).sum())
        nominal_hits += int((proj > nominal).sum())
        trials += proj.size
    print(f"whole capture point, {errors}: {hits} of {trials} past the bound, {nominal_hits} past the nominal")
    assert_within_risk(hits, trials, nominal_hits)


def test_a_chance_bound_without_uncertainty_gives_the_classic_rows():
    c = stacks_all()
    robot = c["robot"]
    for seed in range(3):
        q, v, dv = moving_state(robot, seed)
        last = dv + np.random.default_rng(seed).uniform(-STEP, STEP, dv.shape)
        _, _, _, (A0, ub0, E) = row_bounds(c["all"][("chance", 0.0, 0.0)], robot, robot.model, q, v, dv, last)
        _, _, _, (A1, ub1, _) = row_bounds(c["all"]["classic"], robot, robot.model, q, v, dv, None)
        finite = np.isfinite(ub1)
        for k in (0, 1):
            np.testing.assert_allclose(A0[k * E:(k + 1) * E], A1, atol=1e-12)
            np.testing.assert_allclose(ub0[k * E:(k + 1) * E][finite], ub1[finite], atol=1e-9)


def test_terms_apply_to_chance_rows_and_need_some_polytopes():
    base = ("robot talos, base floating\ncontrol torque, dt 2 ms\n"
            "contact sole = sole(frame left_sole_link, corners [[10, 5, 0], [-10, 5, 0], [-10, -5, 0]] cm, mu 0.3)\n"
            "uncertainty links = polytope([\"*\"], mass 10 %, com 10 mm)\n"
            "level hard dynamics { equations_of_motion(sole) }\n")
    parse_spec(SourceText("cp.stack", base + "level balance { capture_point(sole, chance links, risk 1 %, "
                          "terms all, accel_step 20 rad/s^2) }\n"), "stack")
    with pytest.raises(SpecError) as err:
        parse_spec(SourceText("cp.stack", base + "level balance { capture_point(sole, terms velocity) }\n"), "stack")
    assert "terms velocity needs robust or chance" in str(err.value) and "cp.stack:6:" in str(err.value)


# -- the laws, with the Jacobian's error over a full step box -----------------------------------
#: the bundled specs' accel_step: the rows' slope carries d = v̇ − w to first order, the box only a
#: remainder, so the bound must hold with the last tick's v̇ at the box's corners too
WIDE_STEP = 30.0
HORIZON = 0.05


@pytest.mark.parametrize("law, sampling, errors", [("uniform", "uniform", (0.25, 0.04)),
                                                   ("any", "vertex", (0.1, 0.01))])
def test_a_rigorous_law_holds_over_the_whole_step_box(law, sampling, errors):
    """``law uniform`` under uniform errors and ``law any`` under the vertex law: the whole predicted
    capture point passes an edge within the risk, with accel_step 30 rad/s² and the last tick's v̇
    anywhere in the box — at its corners on odd seeds (where the row's first-order slope is furthest
    from the truth)."""
    c = stacks()
    spec, robot = c["spec"], c["robot"]
    mass, com = errors
    # a 50 ms horizon (Δt of eq. 3.2) makes the Jacobian's error on v̇ − w (× s Δt) the largest part
    # of the rows' uncertainty, so a slope or remainder too small shows as violations
    chance = variant(spec, robot, mass, com, robust=(), chance=("links",), risk=RISK, terms="all",
                     accel_step=WIDE_STEP, law=law, horizon=HORIZON)
    classic = variant(spec, robot, 0.0, 0.0, robust=(), horizon=HORIZON)
    rng = np.random.default_rng(5)
    hits = trials = nominal_hits = 0
    for seed in range(4):
        model = controller_model(robot, seed)
        q, v, dv = moving_state(robot, seed)
        last_dv = dv + (WIDE_STEP * rng.choice([-1.0, 1.0], dv.shape) if seed % 2
                        else rng.uniform(-WIDE_STEP, WIDE_STEP, dv.shape))
        B, z, bound, _ = row_bounds(chance, robot, model, q, v, dv, last_dv)
        _, _, nominal, _ = row_bounds(classic, robot, model, q, v, dv, None)
        xi = sampled_capture_points(model, robot, q, v, dv, z, HORIZON, mass, com, 5000, rng, sampling)
        proj = xi[:, :2] @ B.T
        hits += int((proj > bound).sum())
        nominal_hits += int((proj > nominal).sum())
        trials += proj.size
    print(f"law {law} under {sampling} errors {errors}: {hits} of {trials} past the bound")
    assert_within_risk(hits, trials, nominal_hits)


def test_the_uniform_law_is_broken_by_the_vertex_law_and_any_is_not():
    """The oracle can tell the laws apart: at the corners of every link's box (zero-mean, inside the
    polytope) the position rows of ``law uniform`` are passed far more often than the risk, those of
    ``law any`` not at all more often."""
    c = stacks()
    spec, robot = c["spec"], c["robot"]
    rates = {}
    for law in ("uniform", "any"):
        compiled = variant(spec, robot, 0.1, 0.01, robust=(), chance=("links",), risk=RISK, law=law)
        hits = trials = 0
        rng = np.random.default_rng(2)
        for seed in range(4):
            model = controller_model(robot, seed)
            q, v = state(robot, seed)
            B, bound = bound_of(compiled, robot, model, q, v, capture_point_horizon(spec))
            z = 0.0
            xi = sampled_capture_points(model, robot, q, 0 * v, 0 * v, z, capture_point_horizon(spec), 0.1, 0.01,
                                        5000, rng,
                                        "vertex")
            # position rows: the CoM, not the capture point (v = 0, v̇ = 0 makes them the same up to s)
            proj = xi[:, :2] @ B.T
            hits += int((proj > bound).sum())
            trials += proj.size
        rates[law] = hits / trials
    assert rates["uniform"] > 2 * RISK and rates["any"] <= RISK / 2, rates


def test_law_applies_to_chance_rows_only():
    base = ("robot talos, base floating\ncontrol torque, dt 2 ms\n"
            "contact sole = sole(frame left_sole_link, corners [[10, 5, 0], [-10, 5, 0], [-10, -5, 0]] cm, mu 0.3)\n"
            "uncertainty links = polytope([\"*\"], mass 10 %, com 10 mm)\n"
            "level hard dynamics { equations_of_motion(sole) }\n")
    text = base + "level balance { capture_point(sole, chance links, risk 1 %, law any) }\n"
    parse_spec(SourceText("cp.stack", text), "stack")
    for task, phrase in {"capture_point(sole, robust links, law gaussian)": "law applies to chance rows only",
                         "capture_point(sole, chance links, risk 1 %, law normal)": "gaussian"}.items():
        with pytest.raises(SpecError) as err:
            parse_spec(SourceText("cp.stack", base + f"level balance {{ {task} }}\n"), "stack")
        assert phrase in str(err.value) and "cp.stack:6:" in str(err.value)


def test_the_linearised_slope_bounds_the_exact_fixed_point_over_the_box():
    """The algebra of a chance row's slope (compiler/tasks/capture_point.py linearised_chance_slope),
    against the exact root of its condition: for random link terms y_j(u) = y0_j − (u − u0) e_j and
    F (a scale ‖y(u) + F d‖ that grows with d), u*(d) solves u = t + s0·d + (k/D) ‖y(u) + F d‖; the
    affine u0 + c·d + R must lie above it at the box's corners and inside. Without the remainder R,
    or with the nominal slope s0 alone, it falls below at some corner."""
    import casadi as ca
    from scipy.optimize import brentq
    from lexstack.compiler.tasks.capture_point import linearised_chance_slope
    rng = np.random.default_rng(3)
    short_r = short_slope = 0
    for trial in range(40):
        links, n = int(rng.integers(3, 12)), int(rng.integers(2, 7))
        D, k, step, t = float(rng.uniform(20, 90)), float(rng.uniform(1.5, 3.5)), float(rng.uniform(0.5, 30)), 0.0
        e = rng.uniform(0, 0.1, links) * rng.uniform(1, 8, links)           # √c m X per link
        a = rng.normal(scale=0.05, size=links)                               # per-link a_j
        off = rng.normal(scale=0.02, size=(links, 3)) * rng.uniform(1, 8, links)[:, None]
        Fm = rng.normal(scale=1e-3, size=(links, n)) * rng.uniform(0, 3)
        Fo = rng.normal(scale=1e-3, size=(links, 3, n)) * rng.uniform(0, 3)
        s0 = rng.normal(scale=2e-3, size=n)

        def scale(u, d):
            return np.sqrt(np.sum((e * (a - u) + Fm @ d) ** 2) + np.sum((off + Fo @ d) ** 2))

        def root(d):
            return brentq(lambda u: t + s0 @ d + k * scale(u, d) / D - u, -10, 10)
        if k * np.linalg.norm(e) / D >= 0.9:
            continue
        u0 = root(np.zeros(n)) + 1e-12
        y = np.concatenate([e * (a - u0), off.ravel()])
        E = np.concatenate([e, np.zeros(3 * links)])
        F = np.vstack([Fm, Fo.reshape(3 * links, n)])          # rows: the mass entries, then the offsets'
        sums = (y @ y, E @ y, E @ E, (F.T @ y)[None, :], (E @ F)[None, :], np.sum(F * F, axis=0)[None, :])
        c, R, valid = linearised_chance_slope(u0, *[ca.DM(v) for v in sums], ca.DM(s0[None, :]), k, D, step)
        c, R = np.asarray(c).ravel(), float(R)
        if not bool(valid):
            continue
        corners = step * np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
        inside = rng.uniform(-step, step, (20, n))
        for d in np.vstack([corners, inside]):
            exact = root(d)
            assert u0 + c @ d + R >= exact - 1e-9, (trial, d, u0 + c @ d + R, exact)
        exact_corners = np.array([root(d) for d in corners])
        short_r += bool(np.any(u0 + corners @ c < exact_corners - 1e-9))
        short_slope += bool(np.any(u0 + corners @ s0 < exact_corners - 1e-9))
        assert R >= 0
    assert short_r > 5 and short_slope > 5
