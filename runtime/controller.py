"""The controller: the one place a control tick happens.

A :class:`Controller` holds a compiled stack, the controller's robot model and a
hierarchy solver. Every tick, :meth:`Controller.step` takes the robot state, the
sensor readings and any reference updates, and

1. validates them — a reading that is NaN, ±inf other than "nothing seen", negative,
   missing or of the wrong length is a **sensor fault**; a non-finite state is a
   **state fault**;
2. fills the compiled function's parameters and evaluates every level's rows;
3. checks that the rows are finite, solves the strict hierarchy, and
4. returns the command (:class:`Step`) — or the **fallback command** when the tick
   cannot be solved safely.

Fallback policy (never a dropped row: a tick with a fault does not solve at all):

* velocity mode — hold: zero joint velocity; with ``acceleration_limits`` or ``jerk_limits`` in
  the stack, the fastest stop those limits allow from the last commands sent
  (:func:`braking_command`), so a robot that rejects discontinuous commands accepts it;
* torque mode — the last valid torque command, or gravity compensation of the
  controller's model when there is none yet.

Faults are counted (:attr:`Controller.counters`) and logged (the first 20 through the
``lexstack.runtime`` logger). A soft level that cannot be met is not a fault: the
hierarchy returns the least-violation compromise and the step is ``RELAXED``.

Conventions: ``q`` (nq) and ``v`` (nv) in pinocchio's order. A floating base comes
first: q = (base position in the world [m], base orientation as a unit quaternion
x, y, z, w, joint positions), v = (base linear and angular velocity in the base
frame, joint velocities). Skin readings: one distance per cell [m], ``math.inf``
when the cell sees nothing within its range.
"""
from __future__ import annotations

import enum
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from lexstack.compiler.inputs import TickInputs, perturbed_model
from lexstack.compiler.robots import RobotModel
from lexstack.compiler.stack import CompiledStack, LevelInfo, LevelRows
from lexstack.compiler.stack_records import TargetRecord
from lexstack.dsl import scenario as SC
from lexstack.dsl.errors import LexstackError

from .hqp import FailureReason, HQPSolver, HQPStatus
from .planning import PlanningOptions, damper_active, damper_rows
from .references import References
from .reductions import smallest
from .skin_hold import ReadingHold, nearer

log = logging.getLogger("lexstack.runtime")

#: rows of a level above the last count as relaxed beyond this violation (row units)
RELAXED_TOL = 1e-6
#: fault messages logged per controller before going quiet (all are counted)
LOGGED_FAULTS = 20


class InputError(LexstackError, ValueError):
    """A programming error in what was passed to the controller (wrong state size, unknown
    reference name or shape). Bad sensor *data* is not an error: it is a counted fault."""


class StepStatus(enum.Enum):
    """How a tick ended."""

    OK = "ok"                #: every level above the last is met
    RELAXED = "relaxed"      #: a soft level could not be met: the least-violation compromise
    FALLBACK = "fallback"    #: invalid input or non-finite rows: the fallback command, nothing solved
    FAILED = "failed"        #: the hierarchy could not be solved (hard rows infeasible, solver error): fallback


@dataclass(frozen=True)
class RobotState:
    """The robot's state: ``q`` (nq) and ``v`` (nv) in pinocchio's order (see the module docstring)."""

    q: np.ndarray
    v: np.ndarray


@dataclass(frozen=True)
class SensorFault:
    """One invalid reading: sensor name, cell index (−1: the whole reading) and what was wrong."""

    sensor: str
    cell: int
    kind: str        # "nan", "inf", "negative", "missing", "shape", "lost return held too long"


class Timings(NamedTuple):
    """Where a tick's time went [s]: filling parameters, evaluating the rows, solving, in all."""

    pack: float
    evaluate: float
    solve: float
    total: float


@dataclass(frozen=True)
class InputInfo:
    """One input of the compiled stack: what it is, its shape, unit and frame."""

    name: str
    kind: str            # "state", "sensor", "reference", "target", "model"
    shape: tuple[int, ...]
    unit: str
    frame: str
    doc: str


@dataclass
class Step:
    """The result of one tick.

    ``command`` — joint velocities [rad/s] (velocity mode) or joint torques [N m] (torque mode)
    for ``joints``, in that order. ``x`` — the decision vector (None unless solved).
    ``violations`` — squared violation ‖w‖² per level name. ``relaxed_rows`` — names of rows of
    levels above the last that could not be met. ``levels`` — the evaluated rows of this tick
    (views, valid until the next step). ``problem`` — copies of the rows on ``FAILED``.
    """

    command: np.ndarray
    joints: tuple[str, ...]
    mode: str
    status: StepStatus
    time: float
    x: np.ndarray | None = None
    violations: dict[str, float] = field(default_factory=dict)
    relaxed_rows: tuple[str, ...] = ()
    faults: tuple[SensorFault, ...] = ()
    reason: str | None = None
    qp_solves: int = 0
    timings: Timings | None = None
    levels: list[LevelRows] | None = None
    problem: list[LevelRows] | None = None

    @property
    def ok(self) -> bool:
        """True when the command comes from the hierarchy (OK or RELAXED)."""
        return self.status in (StepStatus.OK, StepStatus.RELAXED)


COUNTERS = ("ticks", "sensor_faults", "state_faults", "nonfinite_rows", "solver_failures", "hard_infeasible",
            "solver_exceptions", "fallback_ticks", "relaxed_ticks", "stalls", "held_returns")


class Controller:
    """A compiled stack ready to tick (see the module docstring). Make one with
    :func:`lexstack.load` or :meth:`Controller.from_compiled`."""

    def __init__(self, compiled: CompiledStack, robot: RobotModel, *, scenario: SC.Scenario | None = None,
                 solver: str = "daqp", model: pin.Model | None = None, planning: PlanningOptions | None = None):
        self.compiled = compiled
        #: where planned references' queries run and when their answers count (default: a worker
        #: process, answers used when they arrive)
        self.planning = planning if planning is not None else PlanningOptions()
        self.robot = robot
        self.scenario = scenario
        #: the model the controller believes (dynamics terms, robust polytopes' centres)
        self.model = model if model is not None else robot.model
        self.tick_inputs = TickInputs(compiled, robot, self.model)
        self.solver = HQPSolver(solver, damping=compiled.damping)
        self._sensor_cells = {g: len(cells) for g, cells in compiled.cells.items()}
        self._sensor_shapes = {g: (n,) for g, n in self._sensor_cells.items()}    # each group's readings
        #: per sensor group with a ``hold``: its lost returns held (runtime/skin_hold.py)
        self._holds = {g: ReadingHold(len(cells), cells[0].range, cells[0].hold, cells[0].approach, cells[0].margin,
                                      cells[0].release)
                       for g, cells in compiled.cells.items() if cells and cells[0].hold > 0}
        #: per sensor group with a declared noise or lag: how much nearer every return is taken [m]
        self._margins = {g: cells[0].margin for g, cells in compiled.cells.items() if cells and cells[0].margin > 0}
        self._joints = tuple(robot.joints)
        self._n_act = robot.n_actuated
        self._base_nv = robot.base_nv
        self._nq, self._nv = robot.nq, robot.nv
        self._last_level = max((i for i, lv in enumerate(compiled.levels) if not lv.hard), default=-1)
        self._level_names = tuple(lv.name for lv in compiled.levels)
        self._damper_rows = damper_rows(compiled.levels)
        self._row_name_arrays: dict[int, np.ndarray] = {}     # per level index: its row names (_row_names)
        self.counters: dict[str, int] = dict.fromkeys(COUNTERS, 0)
        self.references: References | None = None
        self._last_torque: np.ndarray | None = None
        self._tick = 0
        self._logged = 0

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_compiled(cls, directory: str | Path, *, solver: str = "daqp", model: pin.Model | None = None,
                      scenario=None) -> "Controller":
        """A controller for what ``lexstack compile -o DIR`` saved (the robot is loaded from the
        spec stored with it)."""
        from lexstack.compiler.resolve import resolve
        from lexstack.dsl.errors import SourceText
        from lexstack.dsl.loader import parse_spec
        from .loading import load_any_scenario
        compiled = CompiledStack.load(directory)
        spec = parse_spec(SourceText(str(Path(directory) / "spec.stack"), compiled.spec_text), "stack")
        robot = resolve(spec)
        scenario, _ = load_any_scenario(scenario)
        return cls(compiled, robot, scenario=scenario, solver=solver, model=model)

    # -- introspection ----------------------------------------------------------------------
    @property
    def mode(self) -> str:
        """``velocity`` or ``torque``."""
        return self.compiled.mode

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self.compiled.dt

    @property
    def joints(self) -> tuple[str, ...]:
        """Actuated joints, in the order of the command and of the joint part of q and v."""
        return self._joints

    @property
    def levels(self) -> tuple[LevelInfo, ...]:
        """The priority levels, highest first, with their tasks and row names."""
        return tuple(self.compiled.levels)

    @property
    def inputs(self) -> tuple[InputInfo, ...]:
        """Everything :meth:`step` reads: state, sensors, references and targets."""
        r = self.robot
        out = [InputInfo("q", "state", (r.nq,), "rad, m", "pinocchio order; floating base: world position, "
                         "quaternion xyzw", "configuration"),
               InputInfo("v", "state", (r.nv,), "rad/s, m/s", "pinocchio order; floating base: base frame",
                         "generalized velocity")]
        for name, n in self._sensor_cells.items():
            out.append(InputInfo(name, "sensor", (n,), "m", "along each cell's normal",
                                 "distance per skin cell; math.inf: nothing within range"))
        for name, ref in self.compiled.references.items():
            if isinstance(ref, TargetRecord):
                out.append(InputInfo(name, "target", (3,), "m", "world",
                                     "frame target position, or (position (3,), rotation (3, 3))"))
            else:
                out.append(InputInfo(name, "reference", (r.n_actuated,), "rad", "joint space",
                                     "joint reference q_ref, or (q_ref, v_ref)"))
        return tuple(out)

    # -- lifecycle --------------------------------------------------------------------------
    def reset(self, state: RobotState, last_command: np.ndarray | None = None) -> None:
        """Start a run from ``state``: the references' time origin, relative targets and the
        initial CoM and contact poses are taken from it; counters and the fallback memory
        are cleared. Velocity mode: ``last_command`` (n_act, rad/s) is the joint velocity command
        the robot follows now, held (as the last two commands sent, what acceleration and jerk rows
        continue from); default the state's joint velocities."""
        q = self._checked_vector(state.q, self.robot.nq, "q")
        self.tick_inputs.reset(q)
        if self.references is not None:
            self.references.close()
        self.references = References(self.compiled, self.robot, self.scenario, q, self.planning)
        self.counters = dict.fromkeys(COUNTERS, 0)
        for hold in self._holds.values():
            hold.reset()
        self._last_torque = None
        if last_command is not None:
            c0 = self._checked_vector(last_command, self.robot.n_actuated, "last_command").copy()
        elif self.mode == "velocity":
            c0 = np.asarray(state.v, dtype=float)[self._base_nv:].copy()     # its motion continues
        else:
            c0 = pin.computeGeneralizedGravity(self.model, self.model.createData(), q)[self._base_nv:].copy()
        self.tick_inputs.commands = [c0, c0.copy()]
        self._tick = 0
        self._logged = 0

    def follow_commands(self, last: np.ndarray, before: np.ndarray) -> None:
        """The robot's own account of the last two joint commands it applied (n_act each; velocity
        mode [rad/s], torque mode [N m]): what acceleration, jerk and torque-rate rows continue
        from this tick instead of the commands this controller sent — they differ when the robot
        missed a command and extrapolated (a driver reads them from the robot's state)."""
        n = self.robot.n_actuated
        self.tick_inputs.commands = [self._checked_vector(last, n, "last").copy(),
                                     self._checked_vector(before, n, "before").copy()]

    def close(self) -> None:
        """Stop the planning workers of planned references (a controller without any has none; a
        closed controller starts them again at its next :meth:`reset`)."""
        if self.references is not None:
            self.references.close()

    def __enter__(self) -> "Controller":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- the tick -----------------------------------------------------------------------------
    def step(self, state: RobotState, sensors: dict | None = None, references: dict | None = None, *,
             time_s: float | None = None) -> Step:
        """One control tick (see the module docstring). ``sensors`` maps sensor names to readings;
        ``references`` maps reference names to joint references (q_ref or (q_ref, v_ref)) for this
        tick, or frame-target names to new targets (position, or (position, rotation)), kept until
        changed. ``time_s`` is the references' time [s] (default: ticks since :meth:`reset` × dt).
        The first step resets the controller if :meth:`reset` was not called.

        With a simulated planning clock (``planning.clock`` ``modelled`` or ``measured``) the step first
        waits until it is known whether a planning query in flight has answered by ``time_s``; that
        wait is the simulation's, outside the tick's timings. With ``arrival`` (the default) it never
        waits."""
        out = self._step(state, sensors, references, time_s)
        commands = self.tick_inputs.commands
        if commands is not None:
            # the command is the controller's own float array, but the caller may change it: kept as a copy
            self.tick_inputs.commands = [out.command.copy(), commands[0]]
        return out

    def _step(self, state: RobotState, sensors, references, time_s) -> Step:
        if self.references is None:
            self.reset(state)
        if self.references.planned and self.planning.clock != "arrival":
            self.references.settle(time_s if time_s is not None else self._tick * self.dt)
        tick0 = time.perf_counter()
        q = self._checked_vector(state.q, self._nq, "q")
        v = self._checked_vector(state.v, self._nv, "v")
        t = time_s if time_s is not None else self._tick * self.dt
        self._tick += 1
        self.counters["ticks"] += 1
        refs = self.references
        jrefs = refs.joint_refs(t)
        if references:
            jrefs = self._apply_references(references, jrefs)
        distances, faults = self._validated_sensors(sensors)
        # what the cells read, for a planned reference's map of sensed points: the hold and the
        # declared margins are the damper rows' caution, and would add points nothing was seen at
        # (_held puts new arrays in ``distances``: this copy keeps the readings as given)
        seen = dict(distances) if refs.planned else distances
        if not faults:
            faults = self._held(distances, t)
        if faults:
            self.counters["sensor_faults"] += 1
            return self._fallback(q, t, StepStatus.FALLBACK, "sensor fault: " + ", ".join(
                f"{f.sensor}[{f.cell}] {f.kind}" for f in faults[:3]), tick0, faults=tuple(faults))
        # one dot product says "finite" for any usual state; a non-finite or overflowing one is checked entry by entry
        if not math.isfinite(q.dot(q) + v.dot(v)) and not (np.isfinite(q).all() and np.isfinite(v).all()):
            self.counters["state_faults"] += 1
            return self._fallback(q, t, StepStatus.FALLBACK, "non-finite state", tick0)
        c = self.compiled
        ev = self.tick_inputs.rows
        rows = self.tick_inputs.evaluate(q, v, distances, jrefs, refs.targets)
        t_eval = time.perf_counter()
        t_pack = t_eval - ev.last_trigger_s
        if not ev.rows_finite():
            self.counters["nonfinite_rows"] += 1
            return self._fallback(q, t, StepStatus.FALLBACK, "non-finite rows", tick0, rows=rows,
                                  stamps=(t_pack, t_eval, time.perf_counter()))
        try:
            result = self.solver.solve(ev.problem)
        except Exception as exc:   # noqa: BLE001 — a backend's own exception never leaves step()
            self.counters["solver_failures"] += 1
            self.counters["solver_exceptions"] += 1
            self.solver.forget()
            return self._fallback(q, t, StepStatus.FAILED, f"solver raised {type(exc).__name__}: {exc}", tick0,
                                  rows=rows, stamps=(t_pack, t_eval, time.perf_counter()))
        t_solve = time.perf_counter()
        if result.x is None:
            self.counters["solver_failures"] += 1
            if result.reason is FailureReason.HARD_INFEASIBLE:
                self.counters["hard_infeasible"] += 1
            problem = [r.copy() for r in rows]
            return self._fallback(q, t, StepStatus.FAILED, f"solver: {result.message}", tick0, rows=rows,
                                  stamps=(t_pack, t_eval, t_solve), problem=problem, qp_solves=result.qp_solves)
        x = result.x
        self.tick_inputs.previous = x
        if refs.planned:
            refs.observe(t, q, seen, damper_active(self._damper_rows, rows, x))
        if result.stalled:
            self.counters["stalls"] += 1
        status = StepStatus.OK
        relaxed: tuple[str, ...] = ()
        if result.status is HQPStatus.RELAXED:
            self.counters["relaxed_ticks"] += 1
            status = StepStatus.RELAXED
            relaxed = self._relaxed_rows(result.row_violations)
        if c.mode == "torque":
            command = ev.torque(x)
            self._last_torque = command
        else:
            command = x[self._base_nv:].copy() if self._base_nv else x.copy()
        tick1 = time.perf_counter()
        # positional, in Step's field order (command ... levels): half the cost of keywords on a tick
        return Step(command, self._joints, c.mode, status, t, x, dict(zip(self._level_names, result.violations)),
                    relaxed, (), None, result.qp_solves,
                    Timings(t_pack - tick0, t_eval - t_pack, t_solve - t_eval, tick1 - tick0), rows)

    # -- helpers ------------------------------------------------------------------------------
    def _checked_vector(self, a, n: int, what: str) -> np.ndarray:
        arr = np.asarray(a, dtype=float)
        if arr.ndim != 1 or arr.shape[0] != n:
            raise InputError(f"state.{what} must have shape ({n},) for robot '{self.robot.name}', got {arr.shape}")
        return arr

    def _held(self, distances: dict[str, np.ndarray], t: float) -> list[SensorFault]:
        """Each ``hold`` group's readings with its lost returns held, then every return of a group with
        a declared noise or lag taken nearer by its margin (:func:`~.skin_hold.nearer`), and a fault
        per cell held past its hold."""
        faults = []
        for g, hold in self._holds.items():
            distances[g], expired, held = hold.apply(distances[g], t)
            if held:
                self.counters["held_returns"] += held
            if expired.size:
                faults += [SensorFault(g, int(i), "lost return held too long") for i in expired]
        for g, margin in self._margins.items():
            distances[g] = nearer(distances[g], margin)
        return faults

    def _validated_sensors(self, sensors: dict | None) -> tuple[dict[str, np.ndarray], list[SensorFault]]:
        """Readings per sensor as the compiled rows expect them, and every fault found."""
        if not sensors and not self._sensor_cells:          # a stack that reads no sensor, given none
            return {}, []
        sensors = sensors or {}
        if not sensors.keys() <= self._sensor_cells.keys():
            unknown = sensors.keys() - self._sensor_cells.keys()
            raise InputError(f"unknown sensor(s) {', '.join(sorted(unknown))}; this stack reads "
                             f"{', '.join(self._sensor_cells) or 'no sensors'}")
        out, faults = {}, []
        for name, shape in self._sensor_shapes.items():
            d = sensors.get(name)
            if d is None:
                faults.append(SensorFault(name, -1, "missing"))
                continue
            d = np.asarray(d, dtype=float)
            if d.shape != shape:
                faults.append(SensorFault(name, -1, "shape"))
                continue
            # the least reading (NaN when there is one) is not >= 0 for NaN and negatives
            if d.size and not smallest(d) >= 0:
                for i in np.nonzero(~(d >= 0))[0]:
                    faults.append(SensorFault(name, int(i), "nan" if np.isnan(d[i]) else "negative"))
            out[name] = d
        return out, faults

    def _apply_references(self, updates: dict, jrefs: dict) -> dict:
        refs = self.references
        jrefs = dict(jrefs)
        for name, value in updates.items():
            if isinstance(self.compiled.references.get(name), TargetRecord):
                if isinstance(value, tuple):
                    pos, rot = value
                else:
                    pos, rot = value, refs.targets[name][1]
                pos, rot = np.asarray(pos, dtype=float), np.asarray(rot, dtype=float)
                if pos.shape != (3,) or rot.shape != (3, 3):
                    raise InputError(f"target '{name}' needs a position (3,) and optionally a rotation (3, 3)")
                refs.targets[name] = (pos, rot)
            elif name in jrefs:
                q_ref, v_ref = value if isinstance(value, tuple) else (value, np.zeros(self.robot.n_actuated))
                q_ref, v_ref = np.asarray(q_ref, dtype=float), np.asarray(v_ref, dtype=float)
                n = self.robot.n_actuated
                if q_ref.shape != (n,) or v_ref.shape != (n,):
                    raise InputError(f"joint reference '{name}' needs {n} values (joints {', '.join(self.joints)})")
                jrefs[name] = (q_ref, v_ref)
            else:
                raise InputError(f"unknown reference '{name}'; this stack reads "
                                 f"{', '.join(list(jrefs) + list(refs.targets))}")
        return jrefs

    def _relaxed_rows(self, violations: list[np.ndarray]) -> tuple[str, ...]:
        """The names of the rows above the last level missed by more than RELAXED_TOL; ``violations``:
        per level the signed violation of its rows at the answer (HQPResult.row_violations, which
        a relaxed result carries: not computed again here)."""
        names: list[str] = []
        for li, w in enumerate(violations):
            if li == self._last_level or w.size == 0:
                continue
            missed = np.flatnonzero(np.abs(w) > RELAXED_TOL)
            if missed.size:
                # a 1,000-cell skin's relaxed tick misses hundreds of rows: one gather, not a loop
                names.extend(self._row_names(li)[missed].tolist())
        return tuple(names)

    def _row_names(self, level: int) -> np.ndarray:
        """The names of a compiled level's rows as an array (made once per level)."""
        table = self._row_name_arrays.get(level)
        if table is None:
            table = self._row_name_arrays[level] = np.array(self.compiled.levels[level].row_names, dtype=object)
        return table

    def fallback_command(self, q: np.ndarray) -> np.ndarray:
        """The documented safe command (see the module docstring)."""
        if self.mode == "torque":
            if self._last_torque is not None:
                return self._last_torque.copy()
            qq = q if np.isfinite(q).all() else self.robot.neutral()
            g = pin.computeGeneralizedGravity(self.model, self.model.createData(), qq)
            return g[self.robot.base_nv:]
        limits = self.compiled.command_limits
        commands = self.tick_inputs.commands
        if limits and commands is not None:
            n = self.robot.n_actuated
            return braking_command(commands[0], commands[1], np.asarray(limits.get("acceleration", [np.inf] * n)),
                                   np.asarray(limits.get("jerk", [np.inf] * n)), self.dt)
        return np.zeros(self.robot.n_actuated)

    def _fallback(self, q, t, status: StepStatus, reason: str, tick0: float, *, faults=(), rows=None, stamps=None,
                  problem=None, qp_solves: int = 0) -> Step:
        self.counters["fallback_ticks"] += 1
        self.tick_inputs.previous = None             # nothing solved: no previous solution next tick
        if self._logged < LOGGED_FAULTS:
            log.warning("t=%.3f s: fallback command (%s)", t, reason)
        self._logged += 1
        command = self.fallback_command(q)
        tick1 = time.perf_counter()
        if stamps is None:
            stamps = (tick1, tick1, tick1)
        timings = Timings(stamps[0] - tick0, stamps[1] - stamps[0], stamps[2] - stamps[1], tick1 - tick0)
        return Step(command, self.joints, self.mode, status, t, faults=tuple(faults), reason=reason,
                    qp_solves=qp_solves, timings=timings, levels=rows, problem=problem)


def braking_command(last: np.ndarray, before: np.ndarray, accel: np.ndarray, jerk: np.ndarray,
                    dt: float) -> np.ndarray:
    """The next joint velocity command [rad/s] of a stop that keeps the command's acceleration
    within ±``accel`` [rad/s²] and its change per tick within ±``jerk``·dt (``last``, ``before``:
    the last two commands sent; inf: no bound). Per joint, with a the command's acceleration now
    and v_end = v + a|a|/(2 jerk) the velocity it ends at if a is brought to 0 as fast as the jerk
    bound allows, the acceleration is steered towards −sign(v_end) min(accel, sqrt(2 jerk |v_end|))
    at the jerk bound (the time-optimal stop's switching law); a joint whose zero command is within
    both bounds gets 0."""
    last, before = np.asarray(last, dtype=float), np.asarray(before, dtype=float)
    a_now = (last - before) / dt
    with np.errstate(invalid="ignore"):
        v_end = last + a_now * np.abs(a_now) / (2 * jerk)
        target = -np.sign(v_end) * np.minimum(accel, np.sqrt(2 * jerk * np.abs(v_end)))
    target = np.where(np.isfinite(target), target, -last / dt)            # no bound at all: stop now
    a = np.clip(np.clip(target, a_now - jerk * dt, a_now + jerk * dt), -accel, accel)
    stop = (np.abs(last / dt) <= accel) & (np.abs(-last / dt - a_now) <= jerk * dt)
    return np.where(stop, 0.0, last + a * dt)


def load(spec, scenario=None, *, codegen: bool = False, solver: str = "daqp", model: pin.Model | None = None,
         disable: tuple[str, ...] = (), planning: PlanningOptions | None = None) -> Controller:
    """A :class:`Controller` for ``spec`` — a path, spec text (either form) or a ``Spec`` — optionally
    with a scenario (path or ``Scenario``) whose overrides, references, targets and model errors
    apply. ``model`` replaces the controller's model (e.g. your identified inertias);
    ``codegen`` compiles the rows to C (cached); ``disable`` leaves tasks out by label or kind;
    ``planning`` says where planned references' queries run and when their answers count
    (:class:`~lexstack.runtime.planning.PlanningOptions`: a worker process, used on arrival)."""
    from .loading import prepare, scenario_model_errors
    spec, scenario, robot, compiled = prepare(spec, scenario, disable, codegen)
    if model is None:
        me, ce = scenario_model_errors(robot, scenario)
        if me is not None:
            model = perturbed_model(robot, me, ce)
    return Controller(compiled, robot, scenario=scenario, solver=solver, model=model, planning=planning)
