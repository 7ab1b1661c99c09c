"""Scenario documents: the world and the trial a controller spec is run in.

A scenario is YAML (``specs/scenarios/*.yaml``) and is kept separate from the
controller spec: the same ``ur5_skin.stack`` runs in ``ur5-test1`` and ``ur5-test2``.
It names the duration, the initial configuration, the waypoints and targets that
feed the spec's references, obstacles (static or moving), synthetic sensor
readings, perturbations, model errors and parameter overrides.

Frames: positions are in the world frame unless stated otherwise.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from . import units as u
from .errors import Reporter, SourceLoc, SourceText, read_source
from .loader import as_call
from .schema import Node, decode, param
from .spec import Waypoint
from .syntax import SynArg, SynList, SynMap
from .yaml_frontend import parse_yaml


@dataclass(frozen=True)
class PathPoint(Node):
    """Where a moving obstacle is at ``time`` (positions are interpolated linearly)."""

    KIND = "point"
    time: float = param("quantity", "time from start", dim=u.TIME, minimum=0.0)
    position: tuple[float, ...] = param("vec", "obstacle position, world frame", dim=u.LENGTH, length=3)


@dataclass(frozen=True)
class Obstacle(Node):
    name: str = param("name", "obstacle name", default="obstacle")
    position: tuple[float, ...] = param("vec", "centre, world frame", dim=u.LENGTH, length=3,
                                        default=(0.0, 0.0, 0.0))
    rpy: tuple[float, ...] = param("vec", "orientation roll, pitch, yaw", dim=u.ANGLE, length=3,
                                   default=(0.0, 0.0, 0.0))
    path: tuple[PathPoint, ...] = param("nodes", "timed positions of a moving obstacle", node_types=(PathPoint,),
                                        default=())


@dataclass(frozen=True)
class Box(Obstacle):
    KIND = "box"
    size: tuple[float, ...] = param("vec", "full edge lengths x, y, z", dim=u.LENGTH, length=3, minimum=0.0,
                                    exclusive_minimum=True)


@dataclass(frozen=True)
class Sphere(Obstacle):
    KIND = "sphere"
    radius: float = param("quantity", "radius", dim=u.LENGTH, minimum=0.0, exclusive_minimum=True)


@dataclass(frozen=True)
class Capsule(Obstacle):
    KIND = "capsule"
    radius: float = param("quantity", "radius", dim=u.LENGTH, minimum=0.0, exclusive_minimum=True)
    length: float = param("quantity", "length of the cylinder part (along the local z axis)", dim=u.LENGTH,
                          minimum=0.0, exclusive_minimum=True)


@dataclass(frozen=True)
class Crossings(Capsule):
    """A person's forearm and hand (a capsule) that crosses into the workspace again and again at random,
    seeded: it waits at a point of the entry box, moves in a straight line to a point of the reach box at
    a speed drawn in [speed_min, speed_max], stays there ``dwell``, goes back out at the same speed, and
    starts the next crossing about ``every`` seconds after the last one started (uniformly between half
    and one and a half times that, never before the last one is out)."""

    KIND = "crossings"
    name: str = param("name", "obstacle name", default="hand")
    radius: float = param("quantity", "radius", dim=u.LENGTH, minimum=0.0, exclusive_minimum=True, default=0.04)
    length: float = param("quantity", "length of the cylinder part (along the local z axis)", dim=u.LENGTH,
                          minimum=0.0, exclusive_minimum=True, default=0.2)
    every: float = param("quantity", "mean time between the starts of two crossings", dim=u.TIME, minimum=0.0,
                         exclusive_minimum=True, default=6.0, example="6 s")
    speed_min: float = param("quantity", "slowest hand speed", dim=u.SPEED, minimum=0.0, exclusive_minimum=True,
                             default=0.1)
    speed_max: float = param("quantity", "fastest hand speed", dim=u.SPEED, minimum=0.0, exclusive_minimum=True,
                             default=0.5)
    entry_min: tuple[float, ...] = param("vec", "corner of the box the hand comes from, world frame", dim=u.LENGTH,
                                         length=3)
    entry_max: tuple[float, ...] = param("vec", "opposite corner of that box", dim=u.LENGTH, length=3)
    reach_min: tuple[float, ...] = param("vec", "corner of the box the hand reaches into, world frame", dim=u.LENGTH,
                                         length=3)
    reach_max: tuple[float, ...] = param("vec", "opposite corner of that box", dim=u.LENGTH, length=3)
    dwell: float = param("quantity", "time the hand stays at the point it reached", dim=u.TIME, minimum=0.0,
                         default=1.0)
    first: float = param("quantity", "start of the first crossing", dim=u.TIME, minimum=0.0, default=1.0)
    halt: float = param("quantity", "the hand waits rather than come nearer than this to the robot (a person does "
                        "not push into a robot; 0: it keeps to its schedule whatever is in the way)", dim=u.LENGTH,
                        minimum=0.0, default=0.02, example="2 cm")
    seed: int | None = param("int", "seed of the crossings (default: the scenario's)", minimum=0, default=None)

    def schedule(self, duration: float, seed: int) -> tuple[tuple[PathPoint, ...], int]:
        """(timed positions over [0, duration], number of crossings that start before the end)."""
        import numpy as np

        rng = np.random.default_rng(seed)
        lo_e, hi_e = np.array(self.entry_min), np.array(self.entry_max)
        lo_r, hi_r = np.array(self.reach_min), np.array(self.reach_max)
        here = rng.uniform(lo_e, hi_e)
        points, count, t = [(0.0, here)], 0, self.first
        while t < duration:
            entry, reach = rng.uniform(lo_e, hi_e), rng.uniform(lo_r, hi_r)
            speed = rng.uniform(self.speed_min, self.speed_max)
            travel = max(float(np.linalg.norm(reach - entry)) / speed, 1e-3)
            if t > points[-1][0]:
                points.append((t, entry))
            points += [(t + travel, reach), (t + travel + max(self.dwell, 1e-3), reach),
                       (t + 2 * travel + max(self.dwell, 1e-3), entry)]
            count += 1
            out = points[-1][0]
            t = max(t + self.every * rng.uniform(0.5, 1.5), out + 1e-3)
        return tuple(PathPoint(time=float(tt), position=tuple(float(x) for x in p)) for tt, p in points), count


OBSTACLE_KINDS = (Box, Sphere, Capsule, Crossings)


@dataclass(frozen=True)
class Initial(Node):
    """Initial configuration: explicit actuated joint values or an SRDF state."""

    KIND = "initial"
    q: tuple[float, ...] = param("vec", "actuated joint positions (model order)", dim=u.ANGLE, default=())
    state: str | None = param("name", "SRDF group state, e.g. half_sitting", default=None)


@dataclass(frozen=True)
class TrajectorySupply(Node):
    """Waypoints for a ``joint_trajectory`` reference of the spec."""

    KIND = "trajectory"
    reference: str = param("name", "the spec reference these waypoints feed", default="trajectory")
    waypoints: tuple[Waypoint, ...] = param("nodes", "waypoints (first one is the start)", node_types=(Waypoint,))


@dataclass(frozen=True)
class TargetSupply(Node):
    """Position (and orientation) for a ``frame_target`` reference of the spec."""

    KIND = "target"
    name: str = ""
    position: tuple[float, ...] = param("vec", "position, world frame (or offset if relative)", dim=u.LENGTH,
                                        length=3)
    rpy: tuple[float, ...] | None = param("vec", "orientation roll, pitch, yaw", dim=u.ANGLE, length=3, default=None)
    relative: bool = param("bool", "offset from the frame's pose at start", default=False)


@dataclass(frozen=True)
class Sample(Node):
    """A synthetic distance reading at a time (readings are interpolated linearly)."""

    KIND = "sample"
    time: float = param("quantity", "time from start", dim=u.TIME, minimum=0.0, positional=True)
    distance: float = param("quantity", "distance reported by the cell", dim=u.LENGTH, minimum=0.0)


@dataclass(frozen=True)
class CellProfile(Node):
    KIND = "cell"
    cell: int = param("int", "cell index in the sensor group", minimum=0, positional=True)
    profile: tuple[Sample, ...] = param("nodes", "timed readings", node_types=(Sample,))


@dataclass(frozen=True)
class SyntheticDistances(Node):
    """Replace a sensor group's readings with generated distances (thesis §2.5.2)."""

    KIND = "synthetic_distances"
    sensor: str = param("name", "sensor group")
    default: tuple[Sample, ...] = param("nodes", "readings of every cell not listed", node_types=(Sample,))
    cells: tuple[CellProfile, ...] = param("nodes", "per-cell readings", node_types=(CellProfile,), default=())


@dataclass(frozen=True)
class Push(Node):
    """An external force on a body during [at, at + duration]."""

    KIND = "push"
    body: str = param("name", "body (link) pushed")
    force: tuple[float, ...] = param("vec", "force, world frame", dim=u.FORCE, length=3)
    at: float = param("quantity", "start time", dim=u.TIME, minimum=0.0)
    duration: float = param("quantity", "how long", dim=u.TIME, minimum=0.0, exclusive_minimum=True)


@dataclass(frozen=True)
class SensorFault(Node):
    """Corrupt readings of one cell during [start, end]: nan, inf, or stale (frozen)."""

    KIND = "sensor_fault"
    sensor: str = param("name", "sensor group")
    cell: int = param("int", "cell index", minimum=0)
    fault: str = param("choice", "what happens", choices=("nan", "inf", "stale", "negative"))
    start: float = param("quantity", "from", dim=u.TIME, minimum=0.0)
    end: float = param("quantity", "until", dim=u.TIME, minimum=0.0)


@dataclass(frozen=True)
class SkinModel(Node):
    """What a real proximity cell does to its readings, applied to one simulated sensor group's
    rangefinders (seeded by the scenario's seed): zero-mean Gaussian noise on every return, dropouts
    (no return, read as nothing seen), a delay, quantization and a maximum sample rate. Without one
    the readings are exact, every tick."""

    KIND = "skin_model"
    sensor: str = param("name", "sensor group")
    noise: float = param("quantity", "standard deviation of the noise on a return", dim=u.LENGTH, minimum=0.0,
                         maximum=1.0, default=0.0, example="3 mm")
    dropout: float = param("quantity", "share of readings with no return (read as nothing seen)", dim=u.FRACTION,
                           minimum=0.0, maximum=1.0, default=0.0, example="2 %")
    lag: float = param("quantity", "delay of every reading", dim=u.TIME, minimum=0.0, maximum=10.0, default=0.0,
                       example="20 ms")
    quantization: float = param("quantity", "resolution of a return", dim=u.LENGTH, minimum=0.0, maximum=1.0,
                                default=0.0, example="1 mm")
    rate: float | None = param("quantity", "maximum sample rate (a reading is held between samples; default: "
                               "every tick)", dim=u.RATE, minimum=0.0, exclusive_minimum=True, default=None,
                               example="100 Hz")


@dataclass(frozen=True)
class ModelErrors(Node):
    """Errors of the controller's inertial model (the simulator keeps the nominal one), §3.5.1."""

    KIND = "model_errors"
    mass: float = param("quantity", "max relative mass error per link (uniform)", dim=u.FRACTION, minimum=0.0,
                        maximum=0.99, default=0.0)
    com: float = param("quantity", "max CoM error per axis per link (uniform)", dim=u.LENGTH, minimum=0.0,
                       default=0.0)
    seed: int = param("int", "seed of the sampled errors", minimum=0, default=0)
    outside_polytopes: bool = param("bool", "run even though the errors leave the spec's robust or chance "
                                    "polytopes (checked and refused otherwise); the run's summary says "
                                    "outside_guarantee", default=False)


@dataclass(frozen=True)
class Fall(Node):
    """When a balancing trial counts as a fall (see docs/balance.md)."""

    KIND = "fall"
    base_height: float | None = param("quantity", "base (pelvis) height below which the robot has fallen "
                                      "(default: 3/4 of its height at start, at most 75 cm)",
                                      dim=u.LENGTH, minimum=0.0, default=None)

    #: the default base height's share of the base's height at start, and its cap [m]
    DEFAULT_SHARE, DEFAULT_CAP = 0.75, 0.75

    def base_height_for(self, start_height: float) -> float:
        """The fall height [m] for a base that starts at ``start_height`` [m]."""
        if self.base_height is not None:
            return self.base_height
        return min(self.DEFAULT_CAP, self.DEFAULT_SHARE * start_height)
    foot_tilt: float = param("quantity", "sole tilt above which the robot has fallen", dim=u.ANGLE,
                             minimum=0.0, default=0.35)


@dataclass(frozen=True)
class Floor(Node):
    """The simulated floor of a floating-base robot."""

    KIND = "floor"
    friction: float | None = param("quantity", "Coulomb friction between the floor and the soles (default: each "
                                   "contact's own mu from the spec, so the controller's cone is the simulated one)",
                                   minimum=0.0, exclusive_minimum=True, maximum=10.0, default=None)


@dataclass(frozen=True)
class Phase(Node):
    """A named time window reported separately in the run summary."""

    KIND = "phase"
    name: str = param("name", "phase name", positional=True)
    start: float = param("quantity", "from", dim=u.TIME, minimum=0.0)
    end: float = param("quantity", "until", dim=u.TIME, minimum=0.0)


@dataclass(frozen=True)
class Scenario(Node):
    KIND = "scenario"
    name: str = param("string", "scenario name")
    description: str = param("string", "what the scenario shows", default="")
    robot: str | None = param("name", "robot model the scenario is written for", default=None)
    # at most a day: crossing obstacles' paths are drawn over the whole duration when the file is
    # read (a duration of 31 years took hours to check)
    duration: float = param("quantity", "simulated time (at most 24 h)", dim=u.TIME, minimum=0.0,
                            exclusive_minimum=True, maximum=86400.0)
    seed: int = param("int", "seed of every random choice", minimum=0, default=0)
    timestep: float | None = param("quantity", "physics time step (default: from the spec)", dim=u.TIME,
                                   minimum=0.0, exclusive_minimum=True, default=None)
    initial: Initial | None = None
    trajectory: TrajectorySupply | None = None
    targets: tuple[TargetSupply, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    synthetic_distances: SyntheticDistances | None = None
    perturbations: tuple[Push, ...] = ()
    sensor_faults: tuple[SensorFault, ...] = ()
    skin_models: tuple[SkinModel, ...] = ()
    model_errors: ModelErrors | None = None
    fall: Fall = Fall()
    floor: Floor = Floor()
    phases: tuple[Phase, ...] = ()
    overrides: tuple["Override", ...] = ()


@dataclass(frozen=True)
class Override(Node):
    """New values for parameters of one spec task (validated against the spec when applied)."""

    KIND = "override"
    task: str = ""
    params: SynMap | None = None


SECTIONS = ("scenario", "description", "robot", "duration", "seed", "timestep", "initial", "trajectory",
            "targets", "obstacles", "synthetic_distances", "perturbations", "sensor_faults", "skin_models",
            "model_errors", "fall", "floor", "phases", "overrides")
_SCALARS = ("scenario", "description", "robot", "duration", "seed", "timestep")


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario file (YAML)."""
    return parse_scenario(read_source(path))


def parse_scenario(source: SourceText) -> Scenario:
    rep = Reporter(source)
    root = parse_yaml(source)
    start = SourceLoc(source.name, 1, 1)
    if root is None:
        raise rep.fail(start, "empty scenario file", expected="a YAML mapping with scenario, duration, ...")
    if not isinstance(root, SynMap):
        raise rep.fail(root.loc, f"a scenario must be a YAML mapping, got {root.describe()}", choices=SECTIONS)
    for e in root.entries:
        if e.key not in SECTIONS:
            rep.error(e.key_loc, f"unknown scenario section '{e.key}'", expected="a scenario section",
                      choices=SECTIONS, near=e.key)
    head = SynMap(root.loc, tuple(SynArg("name" if e.key == "scenario" else e.key, e.key_loc, e.value)
                                  for e in root.entries if e.key in _SCALARS))
    if root.get("scenario") is None:
        rep.error(start, "missing 'scenario: <name>'")
    fields: dict = {}

    def one(key, cls):
        e = root.get(key)
        if e is not None:
            node = decode(cls, e.value, rep, key)
            if node is not None:
                fields[key] = node

    def many(key, kinds, what):
        e = root.get(key)
        if e is None:
            return
        if not isinstance(e.value, SynList):
            rep.error(e.value.loc, f"'{key}' must be a list, got {e.value.describe()}")
            return
        by_kind = {k.KIND: k for k in kinds}
        out = []
        for item in e.value.items:
            single = len(kinds) == 1 and isinstance(item, SynMap) and not (
                len(item.entries) == 1 and item.entries[0].key in by_kind)
            if single:     # a list of one kind may leave the kind out: [{...}, {...}]
                node = decode(kinds[0], item, rep, what)
                if node is not None:
                    out.append(node)
                continue
            call = as_call(item, rep, what, tuple(by_kind))
            if call is None:
                continue
            node = decode(by_kind[call.kind], call, rep, f"{what} '{call.kind}'")
            if node is not None:
                out.append(node)
        fields[key] = tuple(out)

    one("initial", Initial)
    one("trajectory", TrajectorySupply)
    one("synthetic_distances", SyntheticDistances)
    one("model_errors", ModelErrors)
    one("fall", Fall)
    one("floor", Floor)
    many("obstacles", OBSTACLE_KINDS, "obstacle")
    many("perturbations", (Push,), "perturbation")
    many("sensor_faults", (SensorFault,), "sensor fault")
    many("skin_models", (SkinModel,), "skin model")
    many("phases", (Phase,), "phase")
    tg = root.get("targets")
    if tg is not None:
        if not isinstance(tg.value, SynMap):
            rep.error(tg.value.loc, "'targets' must map reference names to {position: ...}")
        else:
            out = []
            for e in tg.value.entries:
                node = decode(TargetSupply, e.value, rep, f"target '{e.key}'", extra={"name": e.key})
                if node is not None:
                    # a target is placed at its name, which is what the spec must have
                    out.append(dataclasses.replace(node, loc=e.key_loc,
                                                   field_locs=node.field_locs + (("name", e.key_loc),)))
            fields["targets"] = tuple(out)
    ov = root.get("overrides")
    if ov is not None:
        if not isinstance(ov.value, SynMap):
            rep.error(ov.value.loc, "'overrides' must map task names to {parameter: value}")
        else:
            out = []
            for e in ov.value.entries:
                if not isinstance(e.value, SynMap):
                    rep.error(e.value.loc, f"override of '{e.key}' must be a mapping of parameters")
                    continue
                out.append(Override(loc=e.key_loc, task=e.key, params=e.value))
            fields["overrides"] = tuple(out)
    scen = decode(Scenario, head, rep, "scenario", extra=fields)
    rep.raise_if_any()
    _validate(scen, rep)
    rep.raise_if_any()
    return _with_crossings(scen)


def _with_crossings(s: Scenario) -> Scenario:
    """Each ``crossings`` obstacle with its path drawn over the scenario's duration."""
    if not any(isinstance(ob, Crossings) for ob in s.obstacles):
        return s
    obstacles = []
    for ob in s.obstacles:
        if isinstance(ob, Crossings) and not ob.path:
            path, _ = ob.schedule(s.duration, ob.seed if ob.seed is not None else s.seed)
            ob = dataclasses.replace(ob, path=path, position=path[0].position)
        obstacles.append(ob)
    return dataclasses.replace(s, obstacles=tuple(obstacles))


def _validate(s: Scenario, rep: Reporter) -> None:
    names: dict[str, SourceLoc] = {}
    for ob in s.obstacles:
        if ob.name in names:
            rep.error(ob.loc_of("name"), f"duplicate obstacle name '{ob.name}' (first at line {names[ob.name].line})",
                      hint="give each obstacle a 'name'")
        names[ob.name] = ob.loc_of("name")
        times = [p.time for p in ob.path]
        if any(b <= a for a, b in zip(times, times[1:])):
            rep.error(ob.loc_of("path"), "path times must increase")
        if isinstance(ob, Crossings):
            if ob.speed_max < ob.speed_min:
                rep.error(ob.loc_of("speed_max"), f"speed_max {ob.speed_max:g} m/s is below speed_min "
                                                  f"{ob.speed_min:g} m/s")
            for a, b in (("entry_min", "entry_max"), ("reach_min", "reach_max")):
                if any(hi < lo for lo, hi in zip(getattr(ob, a), getattr(ob, b))):
                    rep.error(ob.loc_of(b), f"'{b}' must not be below '{a}' on any axis")
    if s.initial is not None and bool(s.initial.q) == (s.initial.state is not None):
        rep.error(s.initial.loc, "initial needs exactly one of q or state")
    if s.trajectory is not None:
        from .spec import waypoint_problems
        for w, message in waypoint_problems(s.trajectory.waypoints):
            rep.error(w.loc, message)
    syn = s.synthetic_distances
    if syn is not None:
        for prof in (syn.default,) + tuple(c.profile for c in syn.cells):
            back = next((p for a, p in zip(prof, prof[1:]) if p.time < a.time), None)
            if back is not None:
                # at the sample that goes back in time
                rep.error(back.loc_of("time"), "sample times must not decrease")
        seen = set()
        for c in syn.cells:
            if c.cell in seen:
                rep.error(c.loc, f"cell {c.cell} listed twice")
            seen.add(c.cell)
    for f in s.sensor_faults:
        if f.end < f.start:
            rep.error(f.loc_of("end"), "sensor fault ends before it starts")
    modelled = set()
    for m in s.skin_models:
        if m.sensor in modelled:
            rep.error(m.loc_of("sensor"), f"sensor group '{m.sensor}' has a skin model already")
        modelled.add(m.sensor)
    for ph in s.phases:
        if ph.end <= ph.start:
            rep.error(ph.loc_of("end"), f"phase '{ph.name}' ends before it starts")
    tnames = set()
    for t in s.targets:
        if t.name in tnames:
            rep.error(t.loc, f"duplicate target '{t.name}'")
        tnames.add(t.name)


def apply_overrides(spec, scenario: Scenario, source: SourceText | None = None):
    """The spec with the scenario's task parameter overrides applied (checked like the spec)."""
    import dataclasses

    from .loader import validate
    from .schema import _Bad, make_decoder, params_of

    if not scenario.overrides:
        return spec
    rep = Reporter(source) if source is not None else Reporter()
    labels = {t.label: (li, ti, t) for li, lvl in enumerate(spec.levels) for ti, t in enumerate(lvl.tasks)}
    levels = [list(lv.tasks) for lv in spec.levels]
    dec = make_decoder(rep)
    for ov in scenario.overrides:
        hit = labels.get(ov.task)
        if hit is None:
            rep.error(ov.loc, f"override of unknown task '{ov.task}'", expected="a task of the spec",
                      choices=tuple(labels), near=ov.task)
            continue
        li, ti, task = hit
        by_name = {f.name: p for f, p in params_of(type(task))}
        changes = {}
        locs: list = []
        for e in ov.params.entries:
            p = by_name.get(e.key)
            if p is None:
                rep.error(e.key_loc, f"unknown parameter '{e.key}' for {task.KIND}", choices=tuple(by_name), near=e.key)
                continue
            try:
                here = [(e.key, e.value.loc), (e.key + "=", e.key_loc)]
                changes[e.key] = dec.value(e.value, p, f"'{e.key}'", here, e.key)
                locs += here
            except _Bad:
                pass
        # an overridden parameter is placed in the scenario, where its new value is written: a problem
        # with it (checked with the spec below) is reported there
        changed = {key.rstrip("=").split("[", 1)[0] for key, _ in locs}
        kept = tuple((k, v) for k, v in task.field_locs if k.rstrip("=").split("[", 1)[0] not in changed)
        levels[li][ti] = dataclasses.replace(task, **changes, field_locs=kept + tuple(locs))
    rep.raise_if_any()
    out = dataclasses.replace(spec, levels=tuple(dataclasses.replace(lv, tasks=tuple(ts))
                                                 for lv, ts in zip(spec.levels, levels)))
    validate(out, rep)
    rep.raise_if_any()
    return out
