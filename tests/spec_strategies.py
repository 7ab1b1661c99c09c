"""Hypothesis strategies that build valid Spec trees straight from the schema metadata."""
from __future__ import annotations

import dataclasses
import warnings

from hypothesis import strategies as st

from lexstack.dsl import expr as ex
from lexstack.dsl import spec as S
from lexstack.dsl.errors import Reporter
from lexstack.dsl.schema import MISSING, field_default, params_of

RESERVED = {"robot", "control", "sensor", "contact", "uncertainty", "reference", "level", "hard", "expr", "true",
            "false", "in", "name"}

# names that YAML would read as something else unless quoted, and other odd but valid names
YAML_SPECIAL_NAMES = ("yes", "no", "on", "off", "y", "n", "null", "Null", "NULL", "true_", "True", "FALSE", "nan",
                      "inf", "e5", "_", "__init__", "Off", "x1e3")
identifiers = st.one_of(st.from_regex(r"[a-z_][a-z0-9_]{0,7}", fullmatch=True),
                        st.sampled_from(YAML_SPECIAL_NAMES)).filter(lambda s: s not in RESERVED)
text_strings = st.text(st.characters(min_codepoint=32, max_codepoint=0x2FF, blacklist_categories=("Cs",)),
                       min_size=1, max_size=12)


def floats(lo=None, hi=None, exclusive_lo=False):
    lo_v = -1e6 if lo is None else lo
    hi_v = 1e6 if hi is None else hi
    return st.floats(min_value=lo_v, max_value=hi_v, exclude_min=exclusive_lo, allow_nan=False,
                     allow_infinity=False)


def value_for(p, fieldname: str):
    k = p.kind
    if k == "quantity":
        return floats(p.minimum, p.maximum, p.exclusive_minimum)
    if k == "int":
        lo = int(p.minimum) if p.minimum is not None else -1000
        hi = int(p.maximum) if p.maximum is not None else 1000
        return st.integers(min_value=lo, max_value=min(hi, lo + 5000))
    if k == "bool":
        return st.booleans()
    if k == "name":
        return identifiers
    if k == "choice":
        return st.sampled_from(p.choices)
    if k == "string":
        return text_strings
    if k == "names":
        return st.lists(identifiers, min_size=1, max_size=3).map(tuple)
    if k == "strings":
        return st.lists(text_strings, min_size=1, max_size=3).map(tuple)
    if k == "vec":
        n = p.length
        size = st.just(n) if n is not None else st.integers(0, 6)
        return size.flatmap(lambda m: st.lists(floats(), min_size=m, max_size=m).map(tuple))
    if k == "vecs":
        item = floats(p.minimum, p.maximum)
        return st.lists(st.lists(item, min_size=p.length or 3, max_size=p.length or 3).map(tuple),
                        min_size=1, max_size=4).map(tuple)
    if k == "constraint":
        return constraints()
    if k == "nodes":
        return st.lists(st.one_of([node(t) for t in p.node_types]), min_size=1, max_size=3).map(tuple)
    if k == "named":
        # joint-like names (a parameter's name would be read as that parameter)
        return st.lists(st.tuples(identifiers.map(lambda s: f"j_{s}"), floats()), min_size=1, max_size=3,
                        unique_by=lambda kv: kv[0]).map(tuple)
    raise ValueError(k)


def params_of_field(cls, name: str):
    return next(p for f, p in params_of(cls) if f.name == name)


def node(cls, fixed: dict | None = None, **overrides):
    """A strategy for instances of ``cls``; ``overrides`` maps field -> strategy, ``fixed`` -> value."""
    fixed = dict(fixed or {})
    strategies = {}
    for f, p in params_of(cls):
        if f.name in fixed:
            continue
        strat = overrides.get(f.name, value_for(p, f.name))
        d = field_default(f)
        if d is not MISSING and f.name not in overrides:
            strat = st.one_of(st.just(d), strat)
        strategies[f.name] = strat
    return st.fixed_dictionaries(strategies).map(lambda kw: cls(**fixed, **kw))


# -- expressions ----------------------------------------------------------------------------

def expressions():
    leaves = st.one_of(
        floats().map(lambda v: ex.Num(v)),
        st.sampled_from(["q", "com"]).map(ex.Sym),
        identifiers.map(lambda f: ex.Call("position", (ex.Sym(f),))),
        identifiers.map(lambda f: ex.Call("rotation", (ex.Sym(f),))),
    )

    def extend(children):
        return st.one_of(
            st.tuples(st.sampled_from("+-*/"), children, children).map(lambda t: ex.BinOp(*t)),
            children.filter(lambda c: not isinstance(c, ex.Num)).map(ex.Neg),
            st.tuples(children, st.lists(st.integers(0, 5), min_size=1, max_size=2)).map(
                lambda t: ex.Index(t[0], tuple(t[1]))),
            st.lists(children, min_size=1, max_size=3).map(lambda xs: ex.Vector(tuple(xs))),
            children.map(lambda c: ex.Call("norm", (c,))),
            st.tuples(children, children).map(lambda t: ex.Call("dot", t)),
            st.tuples(st.sampled_from(["sin", "cos"]), children).map(lambda t: ex.Call(t[0], (t[1],))),
        )

    return st.recursive(leaves, extend, max_leaves=8)


def constraints():
    e = expressions()
    return st.one_of(
        st.tuples(st.sampled_from(["==", "<=", ">="]), e, e).map(lambda t: ex.Constraint(t[0], t[1], t[2])),
        st.tuples(e, e, e).map(_interval),
    )


def _interval(t):
    """``t[0] in [t[1], t[2]]``, its ends in order when both are constants (a reversed constant
    interval is refused at load: no value lies in it)."""
    lo, hi = ex.constant_value(t[1]), ex.constant_value(t[2])
    if lo is not None and hi is not None and lo > hi:
        t = (t[0], t[2], t[1])
    return ex.Constraint("in", t[0], None, t[1], t[2])


# -- whole specs ------------------------------------------------------------------------------

#: kinds the spec skeleton places itself: every torque spec has exactly one equations_of_motion, in its
#: hard first level
PLACED = (S.EquationsOfMotion,)


def task_pool(mode: str, floating: bool) -> tuple[type, ...]:
    """Every registered task kind a spec in ``mode`` may hold (a new kind is drawn without editing
    this module: the registry, each kind's MODES and FLOATING_ONLY decide)."""
    return tuple(cls for cls in S.TASK_KINDS
                 if mode in cls.MODES and (floating or not cls.FLOATING_ONLY) and cls not in PLACED)


@st.composite
def specs(draw):
    mode = draw(st.sampled_from(["velocity", "torque"]))
    floating = mode == "torque" or draw(st.booleans())
    robot = S.Robot(model=draw(identifiers), base="floating" if floating else "fixed",
                    srdf=draw(st.one_of(st.none(), text_strings)))
    control = draw(node(S.Control, fixed={"mode": mode}))

    sensors = []
    for i in range(draw(st.integers(0, 2))):
        kind = draw(st.sampled_from(S.SENSOR_KINDS))
        sensors.append(draw(node(kind, fixed={"name": f"s{i}"}, range=floats(0.1, 10.0),
                                 # link_cover: ≥ 1 cell per link (≤ 3 links)
                                 cells=st.integers(3, 50) if kind is not S.CellList else
                                 st.lists(node(S.Cell, normal=st.just((0.0, 0.0, 1.0))), min_size=1,
                                          max_size=3).map(tuple))))
    contacts = [draw(node(S.Sole, fixed={"name": f"c{i}"},
                          corners=st.lists(st.tuples(*[floats(-10.0, 10.0)] * 3), min_size=3, max_size=5)
                          .map(tuple)))
                for i in range(draw(st.integers(1 if floating else 0, 2)))]
    uncertainties = [draw(node(S.Polytope, fixed={"name": f"u{i}", "vertices": ()}, mass=floats(0.01, 0.5)))
                     for i in range(draw(st.integers(0, 2)))]
    nq = draw(st.integers(1, 4))
    references = [
        draw(node(S.JointTrajectory, fixed={"name": "t0"},
                  waypoints=st.lists(st.one_of(
                      node(S.Waypoint, fixed={"joints": ()}, q=st.lists(floats(), min_size=nq, max_size=nq).map(tuple)),
                      node(S.Waypoint, fixed={"q": ()},
                           joints=value_for(params_of_field(S.Waypoint, "joints"), "joints"))),
                      max_size=3).map(tuple))),
        draw(st.one_of(st.builds(lambda s: S.JointPosture(name="p0", state=s), identifiers),
                       st.builds(lambda q: S.JointPosture(name="p0", q=tuple(q)),
                                 st.lists(floats(), min_size=1, max_size=4)))),
        # a relative target is an offset from the pose of the one task using it: several tasks may name f0
        draw(node(S.FrameTarget, fixed={"name": "f0", "relative": False})),
    ]

    names = iter(f"task{i}" for i in range(1000))
    declared = {"sensor": sensors, "contact": contacts, "uncertainty": uncertainties, "reference": references}
    pool = [cls for cls in task_pool(mode, floating) if _drawable(cls, declared)]
    levels = []
    if mode == "torque":
        levels.append(S.Level(name="dyn", hard=True, tasks=(S.EquationsOfMotion(
            contacts=tuple(c.name for c in contacts)),)))
    for li in range(draw(st.integers(1, 3))):
        tasks = []
        for _ in range(draw(st.integers(1, 3))):
            cls = draw(st.sampled_from(pool))
            t = draw(_task(cls, control, declared, next(names)))
            tasks.append(draw(_capture_point_variant(t)) if isinstance(t, S.CapturePoint) else t)
        level_name = draw(st.one_of(st.none(), identifiers)) if len(tasks) > 1 else None
        if level_name is not None and (level_name in {lv.label for lv in levels} or level_name.startswith("task")):
            level_name = None                      # level labels are unique (tasks are named task<i>)
        levels.append(S.Level(name=level_name,
                              hard=draw(st.booleans()), tasks=tuple(tasks)))
    return S.Spec(robot=robot, control=control, sensors=tuple(sensors), contacts=tuple(contacts),
                  uncertainties=tuple(uncertainties), references=tuple(references), levels=tuple(levels))


def _drawable(cls, declared: dict) -> bool:
    """Whether the spec declares what every required reference of ``cls`` names (a damper needs a
    sensor, a friction cone a contact)."""
    for f, p in params_of(cls):
        if p.refers in declared and field_default(f) is MISSING and not _choices(p, declared):
            return False
    return True


def _choices(p, declared: dict) -> list[str]:
    """The names a reference parameter may take in this spec: the declarations of the kind it
    refers to (of its ``refers_kinds``), and its built-in names."""
    items = declared[p.refers]
    return [d.name for d in items if not p.refers_kinds or d.KIND in p.refers_kinds] + list(p.builtins)


def _task(cls, control, declared: dict, name):
    """A strategy for a task of kind ``cls`` whose references name the spec's own declarations,
    valid under the spec's ``control`` block."""
    mode = control.mode
    o = {}
    fixed = {"name": name}
    for f, p in params_of(cls):
        if p.modes and mode not in p.modes:
            # parameters that mean something in one control mode only stay at their default in the other
            fixed[f.name] = f.default
        elif p.refers in declared:
            choices = _choices(p, declared)
            if p.kind == "name":
                o[f.name] = st.sampled_from(choices)
            else:
                # every declaration the parameter may name, in order (a task over all contacts, say)
                fixed[f.name] = tuple(choices)
    if hasattr(cls, "gain") and cls is not S.VelocityDamper:
        if mode == "velocity":
            o["gain"] = floats(0.01, 100.0)
        else:
            fixed["gain"] = None
    if hasattr(cls, "kp"):
        if mode == "torque":
            o["kp"] = floats(0.01, 1000.0)
        else:
            fixed["kp"] = None
            fixed["kd"] = None
    if "sensors" in fixed:
        chosen = [s for s in declared["sensor"] if s.name in fixed["sensors"]][:1]
        fixed["sensors"] = tuple(s.name for s in chosen)
        if cls is S.VelocityDamper:
            o["d_min"] = floats(0.001, min(s.range for s in chosen) * 0.9)
    if cls is S.CapturePoint:
        names = fixed["robust"]
        # one consistent reading of the polytopes: worst case (with its terms, and accel_step
        # only for terms all), chance (with a risk), or none at all
        fixed.update(chance=(), risk=None, accel_step=None, law=None)
        if names:
            o["terms"] = st.sampled_from(["position", "velocity"])
        else:
            fixed["terms"] = "position"
    return node(cls, fixed=fixed, **o).filter(lambda t: _meets_its_own_rules(t, declared, control))


def _meets_its_own_rules(task, declared: dict, control) -> bool:
    """The kind's own cross-field rules (its ``check``: two spheres on one link, a stop distance
    beyond the sensor's range; its ``check_control``: a horizon shorter than the period) hold —
    what makes the drawn task a valid spec, not what is tested."""
    refs = {}
    for f, p in params_of(type(task)):
        if p.refers in declared:
            value = getattr(task, f.name)
            named = (value,) if isinstance(value, str) else tuple(value or ())
            refs[f.name] = tuple(d for d in declared[p.refers] if d.name in named)
    rep = Reporter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        task.check(None, refs, rep)
        task.check_control(control, rep)
    return not rep.diagnostics


@st.composite
def _capture_point_variant(draw, task):
    """``task`` (robust over its polytopes) as written, or as terms all / chance."""
    if not task.robust:
        return task
    how = draw(st.sampled_from(["as is", "all", "chance"]))
    if how == "all":
        step = draw(st.one_of(st.none(), st.floats(0.01, 100.0, allow_nan=False)))
        return dataclasses.replace(task, terms="all", accel_step=step)
    if how == "chance":
        risk = draw(st.floats(1e-4, 0.5, allow_nan=False))
        law = draw(st.sampled_from([None, "uniform", "any", "gaussian"]))
        return dataclasses.replace(task, robust=(), terms="position", chance=task.robust, risk=risk, law=law)
    return task

