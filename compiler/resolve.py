"""Resolve a spec's names against its robot model, with errors at spec positions.

Everything that needs the model is checked here: the robot itself, link / frame /
joint names and patterns, SRDF states, waypoint sizes, inertial-uncertainty link
patterns, and the shapes of user expressions.
"""
from __future__ import annotations

import fnmatch
import itertools
from pathlib import Path

import numpy as np

from lexstack.dsl import expr as ex
from lexstack.dsl import spec as S
from lexstack.dsl import units as U
from lexstack.dsl.errors import Reporter, SourceLoc, SpecError, read_source
from lexstack.dsl.schema import params_of

from .robots import ASSETS, RobotDataError, RobotModel, load_robot


def spec_dir(spec: S.Spec) -> Path:
    return Path(spec.loc.file).parent if spec.loc.file not in ("", "<unknown>") else Path.cwd()


def reporter_for(spec: S.Spec) -> Reporter:
    rep = Reporter()
    try:
        rep.add_source(read_source(spec.loc.file))
    except SpecError:
        pass
    return rep


def load_spec_robot(spec: S.Spec, rep: Reporter | None = None) -> RobotModel:
    """The robot model a spec declares; a SpecError at the robot declaration if it cannot be loaded."""
    rep = rep or reporter_for(spec)
    r = spec.robot
    floating = r.base == "floating"
    base = spec_dir(spec)
    try:
        if r.model is not None:
            if r.model not in ASSETS:
                raise rep.fail(r.loc_of("model"), f"unknown robot model '{r.model}'",
                               expected="an example-robot-data model name, or urdf \"path\"",
                               choices=tuple(ASSETS), near=r.model)
            srdf = None
            if r.srdf is not None:
                srdf = base / r.srdf
                if not srdf.exists():
                    raise rep.fail(r.loc_of("srdf"), f"SRDF file not found: {srdf}")
            return load_robot(model=r.model, srdf=srdf, floating=floating)
        path = base / (r.urdf if r.urdf is not None else r.mjcf)
        key = "urdf" if r.urdf is not None else "mjcf"
        if not path.exists():
            raise rep.fail(r.loc_of(key), f"{key.upper()} file not found: {path}")
        srdf = base / r.srdf if r.srdf else None
        if srdf is not None and not srdf.exists():
            raise rep.fail(r.loc_of("srdf"), f"SRDF file not found: {srdf}")
        if key == "mjcf":
            return load_robot(mjcf=path, srdf=srdf, floating=floating)
        return load_robot(urdf=path, srdf=srdf, floating=floating)
    except SpecError:
        raise
    except RobotDataError as exc:
        raise rep.fail(r.loc, str(exc)) from None
    except (RuntimeError, ValueError, OSError) as exc:
        raise rep.fail(r.loc, f"cannot load the robot model: {exc}") from None


def moving_links(robot: RobotModel) -> dict[str, int]:
    """Link name -> pinocchio joint id for each moving body (one per joint; fixed children merged)."""
    out: dict[str, int] = {}
    for jid, name in robot.body_frame_of_joint_child().items():
        if jid > 0:
            out[name] = jid
    return out


def uncertain_links(spec: S.Spec, robot: RobotModel) -> dict[str, list[str]]:
    """Polytope name -> moving links it covers (patterns resolved)."""
    links = moving_links(robot)
    return {p.name: [link for link in links if any(fnmatch.fnmatchcase(link, pat) for pat in p.links)]
            for p in spec.uncertainties}


def truth_mass_bound(mass_error: float) -> float:
    """The relative distance X / (1 − X) of the true mass from an estimate that is off by at most
    ``mass_error`` = X of the true mass (est = true (1 + u), |u| ≤ X): what a polytope centred on
    the estimate needs to contain the truth."""
    return mass_error / (1.0 - mass_error)


def _box_in_vertices(half: float, vertices) -> bool:
    """Whether the ±``half`` box (per axis) lies in the convex hull of ``vertices`` (k × 3)."""
    from scipy.optimize import linprog
    V = np.asarray(vertices, dtype=float).reshape(-1, 3)
    for corner in half * np.array(list(itertools.product((-1.0, 1.0), repeat=3))):
        # corner = Vᵀ λ, λ ≥ 0, Σ λ = 1
        res = linprog(np.zeros(len(V)), A_eq=np.vstack([V.T, np.ones(len(V))]), b_eq=np.r_[corner, 1.0],
                      bounds=(0, None), method="highs")
        if res.status != 0:
            return False
    return True


def errors_outside_polytopes(spec: S.Spec, robot: RobotModel, mass_error: float,
                             com_error: float) -> list[tuple[str, str, str]]:
    """Why model errors of up to ``mass_error`` (relative to the true mass) and ``com_error`` per
    axis [m] on every link with mass put the truth outside the polytopes a robust or chance
    capture-point task of ``spec`` bounds: (field — ``mass`` or ``com`` —, message, hint) per
    reason, [] when every such task's guarantee covers them. A spec without such a task gives []
    (a classic bound promises nothing about model errors)."""
    polys = {p.name: p for p in spec.uncertainties}
    covered = uncertain_links(spec, robot)
    massive = {name for name, j in moving_links(robot).items() if robot.model.inertias[j].mass > 0}
    out: list[tuple[str, str, str]] = []
    need_mass = truth_mass_bound(mass_error) if mass_error < 1.0 else float("inf")
    for _, task in spec.tasks():
        if not isinstance(task, S.CapturePoint) or not (task.robust or task.chance):
            continue
        names = task.robust or task.chance
        if mass_error > 0 or com_error > 0:
            bare = sorted(massive - {link for n in names for link in covered.get(n, ())})
            if bare:
                out.append(("mass" if mass_error > 0 else "com",
                            f"capture_point '{task.label}': {len(bare)} link(s) with mass ({', '.join(bare[:3])}"
                            f"{', ...' if len(bare) > 3 else ''}) are in none of its polytopes "
                            f"({', '.join(names)}), so their errors are outside its bound",
                            "cover every link (polytope([\"*\"], ...)), or give the scenario no model errors"))
        for n in names:
            poly = polys.get(n)
            if poly is None:
                continue
            if need_mass > poly.mass + 1e-12:
                out.append(("mass", f"a mass error of {mass_error:.3g} ({mass_error:.2%}) of the true mass puts the "
                            f"truth up to {need_mass:.2%} from the controller's estimate, outside polytope '{n}' "
                            f"(±{poly.mass:.2%}) of capture_point '{task.label}'",
                            f"a mass error of at most {poly.mass / (1 + poly.mass):.2%} fits ±{poly.mass:.0%}; or "
                            f"widen the polytope to mass {need_mass:.2%}"))
            inside = (_box_in_vertices(com_error, poly.vertices) if poly.vertices
                      else com_error <= poly.com + 1e-12)
            if com_error > 0 and not inside:
                what = "its vertices" if poly.vertices else f"±{poly.com * 1000:g} mm"
                out.append(("com", f"a CoM error of {com_error * 1000:g} mm per axis is outside polytope '{n}' "
                            f"({what}) of capture_point '{task.label}'",
                            f"give at most {poly.com * 1000:g} mm, or widen the polytope" if not poly.vertices
                            else "give a CoM error inside the vertices, or add vertices"))
    return list(dict.fromkeys(out))


def resolve(spec: S.Spec, rep: Reporter | None = None) -> RobotModel:
    """Check every name of ``spec`` against its robot; returns the loaded robot model."""
    rep = rep or reporter_for(spec)
    robot = load_spec_robot(spec, rep)
    from .robots import robot_file_problems
    errors, warnings = robot_file_problems(robot)
    for message in errors:
        rep.error(spec.robot.loc, f"robot file {robot.urdf_path.name}: {message}")
    for message in warnings:
        rep.warn(spec.robot.loc, f"robot file {robot.urdf_path.name}: {message}")
    links = set(robot.links)
    frames = set(robot.frames)
    joints = robot.joints
    n = robot.n_actuated

    def link(node, fieldname: str, value: str):
        if value not in links:
            rep.error(node.loc_of(fieldname), f"unknown link '{value}'", expected=f"a link of robot '{robot.name}'",
                      choices=sorted(links), near=value)

    def frame(node, fieldname: str, value: str):
        if value not in frames:
            rep.error(node.loc_of(fieldname), f"unknown frame '{value}'", expected=f"a frame of robot '{robot.name}'",
                      choices=sorted(frames), near=value)

    def joint_patterns(node, fieldname: str, patterns):
        if not joints:
            rep.error(node.loc, f"robot '{robot.name}' has no actuated joints: a '{node.KIND}' task has nothing "
                                f"to act on", hint="a robot with a floating base only (a drone's body) has no "
                                                   "joints to limit or drive")
            return
        for i, pat in enumerate(patterns):
            if not any(fnmatch.fnmatchcase(j, pat) for j in joints):
                rep.error(node.loc_of(f"{fieldname}[{i}]"), f"joint pattern '{pat}' matches no joint of '{robot.name}'",
                          choices=joints, near=pat)

    checks = {"link": link, "frame": frame}

    def names(node) -> None:
        """Every robot name a node's fields refer to (``refers`` in the schema), nested nodes too."""
        for f, p in params_of(type(node)):
            value = getattr(node, f.name)
            if p.refers == "joint pattern":
                joint_patterns(node, f.name, value)
            elif p.refers in checks:
                for i, v in enumerate(value if isinstance(value, tuple) else (value,)):
                    checks[p.refers](node, f"{f.name}[{i}]" if isinstance(value, tuple) else f.name, v)
            if p.kind == "nodes":
                for child in value:
                    names(child)

    for node in (*spec.sensors, *spec.contacts, *(t for _, t in spec.tasks())):
        names(node)

    covered: dict[str, str] = {}
    mov = moving_links(robot)
    for p in spec.uncertainties:
        for i, pat in enumerate(p.links):
            hits = [link for link in mov if fnmatch.fnmatchcase(link, pat)]
            if not hits:
                rep.error(p.loc_of(f"links[{i}]"), f"link pattern '{pat}' matches no moving link of '{robot.name}'",
                          expected="a pattern over moving links", choices=sorted(mov), near=pat)
            for h in hits:
                if h in covered and covered[h] != p.name:
                    rep.error(p.loc_of(f"links[{i}]"),
                              f"link '{h}' is in both uncertainty '{covered[h]}' and '{p.name}'")
                covered[h] = p.name

    states = set(robot.postures) | set(S.BUILTIN_REFERENCES)
    for r in spec.references:
        if isinstance(r, S.JointTrajectory):
            check_waypoints(r.waypoints, robot, rep)
            if _loops(r) and len(r.waypoints) == 1:
                rep.error(r.loc_of("waypoints"), f"reference '{r.name}' visits its waypoints in a loop and needs "
                                                 f"at least 2, got 1")
            if isinstance(r, S.PlannedTrajectory) and r.goal and len(r.goal) != n:
                rep.error(r.loc_of("goal"), f"goal has {len(r.goal)} joint values, robot '{robot.name}' has {n}",
                          expected=f"{n} values in the order {', '.join(robot.joints)}")
        elif isinstance(r, S.JointPosture):
            if r.state is not None and r.state not in states:
                rep.error(r.loc_of("state"), f"unknown posture '{r.state}'",
                          expected="an SRDF group state or 'initial'", choices=sorted(states), near=r.state)
            if r.q and len(r.q) != n:
                rep.error(r.loc_of("q"), f"posture has {len(r.q)} joint values, robot '{robot.name}' has {n}")

    for _, t in spec.tasks():
        if isinstance(t, S.Expression):
            _check_expression(t, robot, rep)
    if not rep.diagnostics:                       # names first: a family's check reads the robot by them
        from .tasks import ROBOT_CHECKS
        for _, t in spec.tasks():
            check = ROBOT_CHECKS.get(type(t))
            for fieldname, message, hint in (check(t, spec, robot) if check is not None else ()):
                rep.error(t.loc_of(fieldname) if fieldname else t.loc, message, hint=hint)
    rep.raise_if_any()
    return robot


# -- user expressions -------------------------------------------------------------------

class _ShapeError(Exception):
    def __init__(self, loc: SourceLoc, message: str, choices=(), near=None, expected=None):
        super().__init__(message)
        self.loc, self.message, self.choices, self.near, self.expected = loc, message, choices, near, expected


def expression_shape(e: ex.Expr, robot: RobotModel) -> tuple[int, ...]:
    """Shape of an expression: () scalar, (n,) vector, (3, 3) rotation. Raises _ShapeError."""
    frames = robot.frames
    if isinstance(e, ex.Num):
        return ()
    if isinstance(e, ex.Sym):
        if e.name == "q":
            return (robot.n_actuated,)
        if e.name == "com":
            return (3,)
        raise _ShapeError(e.loc, f"unknown name '{e.name}' in expression", choices=ex.SYMBOLS + tuple(ex.FUNCTIONS),
                          near=e.name, expected="q, com, or a function such as position(frame)")
    if isinstance(e, ex.Vector):
        for it in e.items:
            if expression_shape(it, robot) != ():
                raise _ShapeError(it.loc, "vector literal items must be scalars")
        return (len(e.items),)
    if isinstance(e, ex.Call):
        arity = ex.FUNCTIONS.get(e.func)
        if arity is None:
            raise _ShapeError(e.loc, f"unknown function '{e.func}'", choices=tuple(ex.FUNCTIONS), near=e.func)
        if len(e.args) != arity:
            raise _ShapeError(e.loc, f"{e.func}() takes {arity} argument(s), got {len(e.args)}")
        if e.func in ("position", "rotation"):
            a = e.args[0]
            if not isinstance(a, ex.Sym):
                raise _ShapeError(a.loc, f"{e.func}() takes a frame name")
            if a.name not in frames:
                raise _ShapeError(a.loc, f"unknown frame '{a.name}'", choices=sorted(frames), near=a.name,
                                  expected=f"a frame of robot '{robot.name}'")
            return (3,) if e.func == "position" else (3, 3)
        shapes = [expression_shape(a, robot) for a in e.args]
        if e.func == "norm":
            return ()
        if e.func == "dot":
            if shapes[0] != shapes[1] or len(shapes[0]) != 1:
                raise _ShapeError(e.loc, f"dot() needs two vectors of equal length, got shapes {shapes[0]} and "
                                         f"{shapes[1]}")
            return ()
        if shapes[0] != ():
            raise _ShapeError(e.loc, f"{e.func}() takes a scalar")
        return ()
    if isinstance(e, ex.Index):
        shape = expression_shape(e.base, robot)

        def at(i: int) -> SourceLoc:      # where index i is written (the expression's start if unknown)
            return e.index_locs[i] if len(e.index_locs) == len(e.indices) else e.loc
        if len(e.indices) > len(shape):
            raise _ShapeError(at(len(shape)), f"too many indices for a value of shape {shape or 'scalar'}")
        for i, (idx, dim) in enumerate(zip(e.indices, shape)):
            if idx >= dim:
                raise _ShapeError(at(i), f"index {idx} out of range for dimension {i} of size {dim}")
        return shape[len(e.indices):]
    if isinstance(e, ex.Neg):
        return expression_shape(e.arg, robot)
    if isinstance(e, ex.BinOp):
        a, b = expression_shape(e.lhs, robot), expression_shape(e.rhs, robot)
        if e.op in ("*", "/"):
            if a != () and b != ():
                raise _ShapeError(e.loc, f"'{e.op}' needs a scalar on one side (got {a} and {b})")
            return a or b
        if a != b and a != () and b != ():
            raise _ShapeError(e.loc, f"'{e.op}' of shapes {a} and {b}")
        return a or b
    raise _ShapeError(getattr(e, "loc", SourceLoc("?", 0, 0)), "unsupported expression")


def constraint_shape(c: ex.Constraint, robot: RobotModel) -> tuple[int, ...]:
    lhs = expression_shape(c.lhs, robot)
    others = [c.rhs] if c.op != "in" else [c.lo, c.hi]
    for o in others:
        s = expression_shape(o, robot)
        if s != () and s != lhs:
            raise _ShapeError(o.loc, f"the two sides have shapes {lhs or 'scalar'} and {s}")
    if c.op == "in":
        for o in others:
            if any(not isinstance(n, (ex.Num, ex.Neg, ex.BinOp, ex.Vector)) for n in ex.walk(o)):
                raise _ShapeError(o.loc, "interval bounds must be constants")
    if len(lhs) > 1:
        raise _ShapeError(c.lhs.loc, "a constraint must be a scalar or a vector; index the matrix")
    return lhs


def joint_dimensions(robot: RobotModel) -> tuple[U.Dimension, ...] | None:
    """The dimension of each actuated joint's coordinate, in model order: an angle (rad) for a
    revolute or continuous joint, a length (m) for a prismatic one; None if the model has others."""
    first = 2 if robot.floating else 1
    out = []
    for j in list(robot.model.joints)[first:]:
        if j.nv == 0:
            continue
        kind = j.shortname()
        out.append(U.LENGTH if kind.startswith("JointModelP") and "Planar" not in kind else U.ANGLE)
    return tuple(out) if len(out) == robot.n_actuated else None


def _check_expression(t: S.Expression, robot: RobotModel, rep: Reporter) -> None:
    """Shapes against the robot (frames, indices), then units against what its joints are: a joint
    coordinate ``q[i]`` is an angle for a revolute joint and a length for a prismatic one."""
    try:
        constraint_shape(t.constraint, robot)
    except _ShapeError as err:
        loc = err.loc if err.loc.line > 0 else t.loc
        rep.error(loc, err.message, choices=err.choices, near=err.near, expected=err.expected)
        return
    dims = joint_dimensions(robot)
    problem = ex.dimension_problem(t.constraint, dims) if dims is not None else None
    if problem is not None:
        rep.error(problem.loc, problem.message, hint="joint coordinates q[i] are angles (rad) for revolute joints "
                                                     "and lengths (m) for prismatic ones; a bare number is SI")


def _loops(r) -> bool:
    """The reference visits its waypoints in a loop (cycle, or planned with cycle true)."""
    return isinstance(r, S.JointCycle) and (not isinstance(r, S.PlannedTrajectory) or r.cycle)


def check_waypoints(waypoints, robot: RobotModel, rep: Reporter) -> None:
    """A waypoint lists every actuated joint, or names some of them."""
    n = robot.n_actuated
    for i, w in enumerate(waypoints):
        if w.q and len(w.q) != n:
            rep.error(w.loc_of("q"), f"waypoint {i} has {len(w.q)} joint values, robot '{robot.name}' has {n}",
                      expected=f"{n} values in the order {', '.join(robot.joints)}, or joints by name")
        for k, (name, _) in enumerate(w.joints):
            if name not in robot.joints:
                rep.error(w.loc_of(f"joints[{k}]"), f"unknown joint '{name}' in waypoint {i}",
                          expected=f"a joint of robot '{robot.name}'", choices=tuple(robot.joints), near=name)


def cell_count(sensor) -> int:
    """Number of cells a sensor declaration makes."""
    if isinstance(sensor, S.CellList):
        return len(sensor.cells)
    return int(sensor.cells)


def check_scenario_against(scenario, spec: S.Spec | None, robot: RobotModel | None, rep: Reporter) -> None:
    """Scenario checks that need the robot (and, when given, the spec it runs with)."""
    if robot is None:
        return
    n = robot.n_actuated
    states = set(robot.postures)
    if scenario.initial is not None:
        if scenario.initial.q and len(scenario.initial.q) != n:
            rep.error(scenario.initial.loc_of("q"), f"initial q has {len(scenario.initial.q)} values, "
                                                    f"robot '{robot.name}' has {n}")
        if scenario.initial.state is not None and scenario.initial.state not in states:
            rep.error(scenario.initial.loc_of("state"), f"unknown posture '{scenario.initial.state}'",
                      choices=sorted(states), near=scenario.initial.state)
    if scenario.trajectory is not None:
        check_waypoints(scenario.trajectory.waypoints, robot, rep)
    links = set(robot.links)
    for p in scenario.perturbations:
        if p.body not in links:
            rep.error(p.loc_of("body"), f"unknown link '{p.body}'", choices=sorted(links), near=p.body)
    if spec is None:
        return
    me = scenario.model_errors
    if me is not None and not me.outside_polytopes:
        for field, message, hint in errors_outside_polytopes(spec, robot, me.mass, me.com):
            rep.error(me.loc_of(field), message, hint=hint + " (or write 'outside_polytopes: true' to run "
                      "outside the guarantee on purpose: the summary then says so)")
    sensors = {s.name: s for s in spec.sensors}
    syn = scenario.synthetic_distances
    refs = {r.name: r for r in spec.references}
    if scenario.trajectory is not None:
        r = refs.get(scenario.trajectory.reference)
        if not isinstance(r, S.JointTrajectory):
            rep.error(scenario.trajectory.loc_of("reference"),
                      f"the spec has no joint_trajectory, cycle or planned reference "
                      f"'{scenario.trajectory.reference}'",
                      choices=tuple(k for k, v in refs.items() if isinstance(v, S.JointTrajectory)),
                      near=scenario.trajectory.reference)
        elif not scenario.trajectory.waypoints:
            rep.error(scenario.trajectory.loc_of("waypoints"),
                      f"the trajectory for reference '{r.name}' has no waypoints: the arm would have nothing to follow",
                      hint="give at least one waypoint, or leave the trajectory section out")
        elif _loops(r) and len(scenario.trajectory.waypoints) < 2:
            rep.error(scenario.trajectory.loc_of("waypoints"),
                      f"reference '{r.name}' visits its waypoints in a loop and needs at least 2, "
                      f"got {len(scenario.trajectory.waypoints)}")
    for tgt in scenario.targets:
        if not isinstance(refs.get(tgt.name), S.FrameTarget):
            rep.error(tgt.loc, f"the spec has no frame_target reference '{tgt.name}'",
                      choices=tuple(k for k, v in refs.items() if isinstance(v, S.FrameTarget)), near=tgt.name)
    overridden = {t.name: t for t in scenario.targets}
    relative = {name: (overridden[name].relative if name in overridden else r.relative)
                for name, r in refs.items() if isinstance(r, S.FrameTarget)}
    for name, message in S.relative_target_problems(spec, relative):
        if name in overridden:
            rep.error(overridden[name].loc, message, hint="declare one relative frame_target per task in the spec")
    named = ([(syn, syn.sensor)] if syn is not None else []) + [(f, f.sensor) for f in scenario.sensor_faults]
    named += [(m, m.sensor) for m in scenario.skin_models]
    for node, name in named:
        if name not in sensors:
            rep.error(node.loc_of("sensor"), f"the spec has no sensor group '{name}'", choices=tuple(sensors),
                      near=name)
    # cell indices within the sensor group's cells
    cells = [(c, syn.sensor) for c in syn.cells] if syn is not None else []
    cells += [(f, f.sensor) for f in scenario.sensor_faults]
    for node, name in cells:
        if name in sensors:
            n = cell_count(sensors[name])
            if not 0 <= node.cell < n:
                rep.error(node.loc_of("cell"), f"cell {node.cell} is out of range: sensor '{name}' has {n} cells "
                          f"(0 to {n - 1})")
