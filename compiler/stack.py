"""Lower a Spec to a :class:`CompiledStack`: decision variables, ordered levels and one
CasADi function from the tick's parameters to every level's rows ``(A, lb, ub)``.

The function exists in two forms built from the same expressions:

* ``function`` — named inputs (one per parameter slot) and outputs ``A_<k>``, ``lb_<k>``,
  ``ub_<k>`` for each level k: for inspection, tests and ``lexstack compile``;
* ``flat`` — the same inputs and one output vector (all levels' A row by row, then lb,
  ub, the torque map, and the last level's normal equations when it is a least-squares
  level), used on the hot path through a zero-copy CasADi buffer (:class:`RowsEvaluator`:
  each input read from its slice of one packed vector, or in place from an array bound to
  it), optionally code-generated to C (:mod:`lexstack.compiler.codegen`).
"""
from __future__ import annotations

import hashlib
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S
from lexstack.dsl.errors import LexstackError, Reporter, SpecError
from lexstack.dsl.writer import to_text

from .ldp import factor_check, inverse_cholesky_factor
from .lowering import LoweringContext, LoweringError, ParamSlot, Rows, Variable, weighted
from .records import TargetPose, record_from_json
from .resolve import reporter_for, resolve
from .robots import RobotModel, inertia_hash
from .skin import SkinCell, SkinError, expand_sensors
from .tasks import FAMILIES, LOWERINGS
from .stack_records import (ContactRecord, CycleRecord, PlannedRecord, PostureRecord, TargetRecord,
                            TrajectoryRecord, WaypointRecord, contact_from_json, record_to_json, reference_from_json)
from .tick_problem import OutputLayout, TickProblem

FORMAT_VERSION = 19     # 5: M(q) is read from the upper triangle of its parameter; 6: normal equations;
#                         7: a planned reference's ahead; 8: contacts held as one wrench; 9: an input per parameter;
#                         10: the inverse Cholesky factor of the last level's objective, and a flat
#                         function of the rows' non-constant entries only; 11: the least-distance
#                         linear term −R⁻ᵀLᵀb; 12: the monitored rows of a task and their unit; 13: command limits
#                         16: references and contacts saved as typed records (compiler/stack_records.py)
#                         17: a damper's obstacle-approach record holds its group's margin
#                         18: the support polygon is computed in the compiled function (no B, b, z parameters)
#                         19: the stacked A is written row by row (its levels' row blocks contiguous)


#: the flat function returns its non-constant entries as runs; two runs this few constants apart
#: are one (a cache line of doubles): with A written row by row, the structural zeros inside each
#: row would otherwise split every row into its own outputs (a 128-cell UR5 skin: 644 outputs, and
#: its C compiled in 61 s instead of 25 s)
RUN_GAP = 8
#: runs are merged only when there are more than this many: below, the outputs cost the C compiler
#: nothing that shows, and every merged constant is one more instruction a tick of CasADi's virtual
#: machine runs (the 8-cell UR5: 44 runs, 1,409 instructions against 1,574 merged into 4)
MERGE_MIN_RUNS = 64


class CompiledStackError(LexstackError, ValueError):
    """A saved compiled stack cannot be loaded (missing files, another format version), or is
    asked for what its mode does not have (the torque map of a velocity-mode stack)."""


class ModelMismatchError(LexstackError, ValueError):
    """The controller model differs from the one whose inertias a stack's rows were built from."""


@dataclass(frozen=True)
class TaskRows:
    """Where one task's rows sit inside its level."""

    label: str
    kind: str
    start: int
    stop: int
    weight: float
    eq: bool
    #: the family's MONITOR key: the runtime logs these rows' rates and bounds under it
    monitor: str | None = None
    #: the family declares DAMPER: its rows hold the robot back from an obstacle (a planned
    #: reference's stall monitor watches whether one of them is active)
    damper: bool = False
    #: which of the task's rows are monitored (offsets from ``start``; all of them when the family
    #: declares no MONITOR_ROWS) and the unit of their violation in the summary key
    monitor_rows: tuple[int, ...] = ()
    monitor_unit: str = "mps"
    #: the family's GAUGE: (name, unit, scale, offset) of a quantity its monitored rows' bounds tell,
    #: value = scale · ub + offset where ub is finite (a distance damper's distance: ub / K + d_min)
    gauge: tuple | None = None


@dataclass(frozen=True)
class LevelInfo:
    name: str
    hard: bool
    tasks: tuple[TaskRows, ...]
    row_names: tuple[str, ...]
    eq: tuple[bool, ...]

    @property
    def n_rows(self) -> int:
        return len(self.row_names)

    @property
    def n_eq(self) -> int:
        return sum(self.eq)

    @property
    def n_ineq(self) -> int:
        return self.n_rows - self.n_eq


@dataclass
class LevelRows:
    """One level's numbers for one tick: lb ≤ A x ≤ ub (A: m×n); ``eq`` marks equality rows
    (lb == ub). The compiled stack's evaluation returns views into its output buffer — the
    same objects every tick, overwritten by the next evaluation — and the solver takes them
    as they are."""

    A: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    eq: np.ndarray
    hard: bool = False
    name: str = ""

    def copy(self) -> "LevelRows":
        """A copy that outlives the tick."""
        return LevelRows(self.A.copy(), self.lb.copy(), self.ub.copy(), self.eq.copy(), self.hard, self.name)


class CompiledStack:
    """A compiled controller: what the runtime evaluates and solves every tick."""

    def __init__(self, *, spec_text: str, spec_hash: str, robot: str, floating: bool, mode: str, dt: float,
                 damping: float, n: int, variables: list[Variable], levels: list[LevelInfo],
                 params: list[ParamSlot], function: ca.Function, flat: ca.Function, n_act: int,
                 cells: dict[str, list[SkinCell]], contacts: dict[str, ContactRecord], references: dict,
                 model_hash: str, inertia_tasks: tuple[str, ...], flat_runs: list[tuple[int, int]],
                 flat_constants: np.ndarray, command_limits: dict | None = None):
        self.spec_text = spec_text
        #: velocity mode: per actuated joint the tightest ``acceleration`` [rad/s²] and ``jerk``
        #: [rad/s³] bounds the stack's acceleration_limits and jerk_limits tasks put on the command
        #: (inf where none): what the fallback's braking obeys
        self.command_limits = command_limits or {}
        #: content hash (:func:`~lexstack.compiler.robots.inertia_hash`) of the model compiled with
        self.model_hash = model_hash
        #: tasks whose rows hold that model's inertias as constants (e.g. a velocity-mode ``com``);
        #: empty when every inertial quantity is a tick parameter of the controller's model
        self.inertia_tasks = tuple(inertia_tasks)
        self.spec_hash = spec_hash
        self.robot = robot
        self.floating = floating
        self.mode = mode
        self.dt = dt
        self.damping = damping
        self.n = n
        self.variables = variables
        self.levels = levels
        self.params = params
        self.function = function
        self.flat = flat
        self.flat_source = flat       # the CasADi (SX) version, kept when ``flat`` is code-generated
        self._params_read: tuple[bool, ...] | None = None
        #: where ``flat``'s outputs go in the output vector: output k is entries flat_runs[k] = (start, stop)
        self.flat_runs = [(int(a), int(b)) for a, b in flat_runs]
        #: the output vector's entries that are constants of the expressions (the others are 0 here)
        self.flat_constants = np.asarray(flat_constants, dtype=float)
        self.cells = cells
        self.contacts = contacts
        self.references = references
        self.param_offsets: dict[str, tuple[int, int]] = {}
        off = 0
        for p in params:
            self.param_offsets[p.name] = (off, off + p.size)
            off += p.size
        self.n_params = off
        #: where every output lies in the flat function's output vector (one value: the flat
        #: function is assembled in its order and the evaluator reads its views from it)
        self.layout = OutputLayout.of(levels, n, mode, n_act, damping)
        self._row_starts = list(self.layout.row_starts)
        self.n_rows = self.layout.n_rows
        self.n_act = n_act
        self.n_out = off = self.layout.size
        if self.flat_constants.shape != (off,) or (self.flat_runs and self.flat_runs[-1][1] > off):
            raise CompiledStackError(f"the flat function's layout ({self.flat_constants.shape[0]} entries) is not "
                                     f"this stack's ({off})")
        self._eq = [np.array(lv.eq, dtype=bool) for lv in levels]
        self._evaluator = None
        self.codegen_library: str | None = None

    def target_frames(self) -> dict[str, str | None]:
        """Frame target name -> the frame its task drives (None for a CoM task), first use wins."""
        out: dict[str, str | None] = {}
        for slot in self.params:
            if isinstance(slot.input, TargetPose):
                out.setdefault(slot.input.target, slot.input.frame)
        return out

    def check_controller_model(self, model) -> None:
        """Refuse a controller model (``pinocchio.Model``) other than the one whose inertias the
        rows baked in at compile time; any model is fine when none did."""
        if not self.inertia_tasks:
            return
        from .robots import inertia_hash
        got = inertia_hash(model)
        if got != self.model_hash:
            raise ModelMismatchError(
                f"task(s) {', '.join(self.inertia_tasks)} were compiled with the inertias of model "
                f"{self.model_hash[:12]}, the controller model is {got[:12]}: compile the stack for that model")

    # -- evaluation -------------------------------------------------------------------
    @property
    def params_read(self) -> tuple[bool, ...]:
        """Per parameter, whether any output of the flat function depends on it (worked out once, from
        the CasADi expressions: ~0.2 s on Talos). A parameter none depends on changes no row — the
        joint velocities of a velocity-mode stack whose rows read only positions."""
        if self._params_read is None:
            f = self.flat_source
            symbols = f.sx_in()
            outputs = ca.vertcat(*f.call(symbols)) if f.n_out() else ca.SX(0, 1)
            self._params_read = tuple(bool(ca.depends_on(outputs, s)) for s in symbols)
        return self._params_read

    def evaluator(self) -> "RowsEvaluator":
        """A new evaluation buffer of this stack's rows (a controller keeps its own, see
        :class:`RowsEvaluator`)."""
        return RowsEvaluator(self)

    def _ensure_evaluator(self) -> "RowsEvaluator":
        if self._evaluator is None:
            self._evaluator = RowsEvaluator(self)
        return self._evaluator

    def stacked_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every level's rows as one (A (M×n), lb, ub, eq), highest level first — views of the
        buffer :meth:`evaluate_flat` fills; level k is rows ``row_starts[k]:row_starts[k+1]``."""
        return self._ensure_evaluator().stacked

    def normal_equations(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The last level's normal equations (LᵀL (n×n), Lᵀb (n,)) for its rows L x = b, as
        views of the buffer :meth:`evaluate_flat` fills (computed in the compiled function, which
        knows L's structural zeros); None unless that level is soft and all equalities."""
        return self._ensure_evaluator().normal

    @property
    def row_starts(self) -> list[int]:
        return list(self._row_starts)

    def flat_vector(self, function: ca.Function, args) -> np.ndarray:
        """The whole output vector (see :func:`_flat_function`) of ``function`` — the flat function
        or its CasADi source — on the parameter matrices ``args``: the constants and every output."""
        out = self.flat_constants.copy()
        results = function.call(list(args))
        for (a, b), value in zip(self.flat_runs, results):
            out[a:b] = np.asarray(value).ravel()
        return out

    def evaluate_flat(self, p: np.ndarray) -> list[LevelRows]:
        """Rows of every level for a packed parameter vector (see :meth:`pack`).

        The arrays are views into one output buffer, overwritten by the next call: copy what
        must outlive the tick (:meth:`LevelRows.copy`)."""
        return self._ensure_evaluator().evaluate(p)

    def rows_finite(self) -> bool:
        """After an :meth:`evaluate_flat`: see :meth:`RowsEvaluator.rows_finite`."""
        return self._ensure_evaluator().rows_finite()

    def torque(self, x: np.ndarray) -> np.ndarray:
        """Torque mode: τ of x with the torque map of the last :meth:`evaluate_flat`
        (:meth:`RowsEvaluator.torque`)."""
        return self._ensure_evaluator().torque(x)

    def command_map(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Torque mode: (A, b) with τ = A x + b from the last evaluation; None in velocity mode."""
        return self._ensure_evaluator().command_map()

    def pack(self, values: dict[str, np.ndarray]) -> np.ndarray:
        """Pack named parameter values (column-major for matrices) into the flat input vector."""
        p = np.zeros(self.n_params)
        for slot in self.params:
            a, b = self.param_offsets[slot.name]
            if slot.name not in values:
                raise KeyError(f"missing parameter '{slot.name}' ({slot.input.describe()})")
            p[a:b] = np.asarray(values[slot.name], dtype=float).reshape((slot.rows, slot.cols)).ravel(order="F")
        return p

    def evaluate(self, values: dict[str, np.ndarray]) -> list[LevelRows]:
        return self.evaluate_flat(self.pack(values))

    # -- description --------------------------------------------------------------------
    def structure(self) -> str:
        """Human-readable structure: variables, then per level tasks, rows, equalities, inequalities."""
        lines = [f"compiled stack for robot {self.robot} ({self.mode} mode, dt {self.dt * 1000:g} ms), "
                 f"spec hash {self.spec_hash[:12]}"]
        lines.append(f"variables ({self.n}): " + ", ".join(f"{v.name}[{v.size}]" for v in self.variables))
        lines.append(f"parameters ({self.n_params} numbers): " + ", ".join(
            f"{p.name}[{p.rows}x{p.cols}]" if p.cols > 1 else f"{p.name}[{p.rows}]" for p in self.params))
        lines.append(f"levels ({len(self.levels)}):")
        for i, lv in enumerate(self.levels, 1):
            lines.append(f"  {i}. {lv.name}{' (hard)' if lv.hard else ''}: {lv.n_rows} rows "
                         f"({lv.n_eq} equalities, {lv.n_ineq} inequalities)")
            for t in lv.tasks:
                w = f", weight {t.weight:g}" if t.weight != 1.0 else ""
                lines.append(f"       {t.label} ({t.kind}): {t.stop - t.start} {'equality' if t.eq else 'inequality'}"
                             f" rows{w}")
        return "\n".join(lines)

    def summary_json(self) -> dict:
        return {
            "robot": self.robot, "mode": self.mode, "dt": self.dt, "spec_hash": self.spec_hash,
            "variables": [asdict(v) for v in self.variables],
            "levels": [{"name": lv.name, "hard": lv.hard, "rows": lv.n_rows, "equalities": lv.n_eq,
                        "inequalities": lv.n_ineq,
                        "tasks": [asdict(t) for t in lv.tasks]} for lv in self.levels],
        }

    # -- persistence ----------------------------------------------------------------------
    def save(self, directory: str | Path) -> Path:
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        self.function.save(str(d / "rows.casadi"))
        self.flat_source.save(str(d / "rows_flat.casadi"))
        meta = {
            "format": FORMAT_VERSION, "spec_hash": self.spec_hash, "robot": self.robot, "floating": self.floating,
            "mode": self.mode, "dt": self.dt, "damping": self.damping, "n": self.n, "n_act": self.n_act,
            "variables": [asdict(v) for v in self.variables],
            "levels": [{"name": lv.name, "hard": lv.hard, "row_names": list(lv.row_names), "eq": list(lv.eq),
                        "tasks": [asdict(t) for t in lv.tasks]} for lv in self.levels],
            "params": [{"name": p.name, "rows": p.rows, "cols": p.cols, "input": p.input.to_json(), "doc": p.doc}
                       for p in self.params],
            "cells": {g: [asdict(c) for c in cs] for g, cs in self.cells.items()},
            "contacts": {k: record_to_json(c) for k, c in self.contacts.items()},
            "references": {k: record_to_json(r) for k, r in self.references.items()},
            "command_limits": self.command_limits,
            "codegen_library": self.codegen_library, "model_hash": self.model_hash,
            "inertia_tasks": list(self.inertia_tasks), "flat_runs": self.flat_runs, "flat_size": self.n_out,
            "flat_constants": {str(i): float(self.flat_constants[i]) for i in np.flatnonzero(self.flat_constants)},
        }
        (d / "stack.json").write_text(json.dumps(meta, indent=1), encoding="utf-8")
        (d / "spec.stack").write_text(self.spec_text, encoding="utf-8")
        (d / "structure.txt").write_text(self.structure() + "\n", encoding="utf-8")
        return d

    @classmethod
    def load(cls, directory: str | Path) -> "CompiledStack":
        d = Path(directory)
        meta = json.loads((d / "stack.json").read_text(encoding="utf-8"))
        if meta.get("format") != FORMAT_VERSION:
            raise CompiledStackError(f"{d} was compiled by an incompatible lexstack (format {meta.get('format')}, "
                                     f"this one reads {FORMAT_VERSION}): compile the spec again")
        levels = [LevelInfo(lv["name"], lv["hard"], tuple(TaskRows(**dict(t, monitor_rows=tuple(t["monitor_rows"]),
                                                                          gauge=tuple(t["gauge"]) if t.get("gauge")
                                                                          else None))
                                                               for t in lv["tasks"]), tuple(lv["row_names"]),
                            tuple(lv["eq"])) for lv in meta["levels"]]
        flat_source = ca.Function.load(str(d / "rows_flat.casadi"))
        flat = flat_source
        lib = meta.get("codegen_library")
        if lib:
            from .codegen import load_library
            flat = load_library(Path(lib), "rows_flat", reference=flat_source) or flat_source
        stack = cls(spec_text=(d / "spec.stack").read_text(encoding="utf-8"), spec_hash=meta["spec_hash"],
                    robot=meta["robot"], floating=meta["floating"], mode=meta["mode"], dt=meta["dt"],
                    damping=meta["damping"], n=meta["n"], variables=[Variable(**v) for v in meta["variables"]],
                    levels=levels, n_act=meta["n_act"],
                    params=[ParamSlot(p["name"], p["rows"], p["cols"], record_from_json(p["input"]), p["doc"])
                            for p in meta["params"]],
                    function=ca.Function.load(str(d / "rows.casadi")), flat=flat,
                    cells={g: [SkinCell(**{**c, "position": tuple(c["position"]), "normal": tuple(c["normal"])})
                               for c in cs] for g, cs in meta["cells"].items()},
                    contacts={k: contact_from_json(c) for k, c in meta["contacts"].items()},
                    references={k: reference_from_json(r) for k, r in meta["references"].items()},
                    command_limits=meta["command_limits"],
                    model_hash=meta["model_hash"], inertia_tasks=tuple(meta["inertia_tasks"]),
                    flat_runs=[tuple(r) for r in meta["flat_runs"]],
                    flat_constants=_constants_from_json(meta["flat_constants"], meta["flat_size"]))
        stack.flat_source = flat_source
        stack.codegen_library = lib if flat is not flat_source else None
        return stack


def spec_hash(spec: S.Spec, robot: RobotModel, options: dict) -> str:
    """Hash of everything the compiled function depends on (never the file name)."""
    import importlib.metadata as md
    h = hashlib.sha256()
    h.update(to_text(spec).encode())
    h.update(json.dumps(options, sort_keys=True).encode())
    h.update(Path(robot.urdf_path).read_bytes())
    for pkg in ("casadi", "pin", "lexstack"):
        try:
            h.update(f"{pkg}={md.version(pkg)}".encode())
        except md.PackageNotFoundError:
            h.update(f"{pkg}=?".encode())
    h.update(str(FORMAT_VERSION).encode())
    return h.hexdigest()


def compile_spec(spec: S.Spec, robot: RobotModel | None = None, *, disable: tuple[str, ...] = (),
                 rep: Reporter | None = None) -> CompiledStack:
    """Lower ``spec`` (tasks named in ``disable`` left out) to a CompiledStack.

    ``robot`` is the model used for compile-time constants (limits, polytope vertices);
    by default the spec's robot is loaded and every name resolved first.
    """
    rep = rep or reporter_for(spec)
    if robot is None:
        robot = resolve(spec, rep)
    spec = _without(spec, disable, rep)
    try:
        cells = expand_sensors(spec, robot)
    except SkinError as exc:
        raise rep.fail(spec.sensors[0].loc if spec.sensors else spec.loc, str(exc)) from None
    _check_planned(spec, rep)
    ctx = LoweringContext(spec, robot, cells)
    level_rows: list[list[tuple[S.Task, Rows]]] = []
    inertia_tasks: list[str] = []
    for level in spec.levels:
        rows = []
        for t in level.tasks:
            ctx.kin.used_inertias = False
            try:
                r = LOWERINGS[type(t)](t, ctx)
            except LoweringError as exc:
                raise rep.fail(exc.loc, exc.message, hint=exc.hint) from None
            rows.append((t, weighted(r, t.weight) if not level.hard else r))
            if ctx.kin.used_inertias:
                inertia_tasks.append(t.label)
        level_rows.append(rows)

    levels, outs, out_names = [], [], []
    for li, (level, rows) in enumerate(zip(spec.levels, level_rows)):
        tasks, names, eqs, As, lbs, ubs = [], [], [], [], [], []
        start = 0
        for t, r in rows:
            family = FAMILIES[type(t)]
            watched = getattr(family, "MONITOR_ROWS", None)
            monitor_rows = tuple(i for i, name in enumerate(r.names) if watched is None or watched(name))
            gauge = family.GAUGE(t) if hasattr(family, "GAUGE") else None
            tasks.append(TaskRows(t.label, t.KIND, start, start + r.m, t.weight, r.eq,
                                  getattr(family, "MONITOR", None), bool(getattr(family, "DAMPER", False)),
                                  monitor_rows, getattr(family, "MONITOR_UNIT", "mps"),
                                  tuple(gauge) if gauge is not None else None))
            start += r.m
            names += r.names
            eqs += [r.eq] * r.m
            As.append(r.A)
            lbs.append(r.lb)
            ubs.append(r.ub)
        A = ca.vertcat(*As) if As else ca.SX.zeros(0, ctx.n)
        lb = ca.vertcat(*lbs) if lbs else ca.SX.zeros(0, 1)
        ub = ca.vertcat(*ubs) if ubs else ca.SX.zeros(0, 1)
        label = level.name if level.name is not None else level.label
        levels.append(LevelInfo(label, level.hard, tuple(tasks), tuple(names), tuple(eqs)))
        outs += [A, lb, ub]
        out_names += [f"A_{li + 1}", f"lb_{li + 1}", f"ub_{li + 1}"]

    # the command: velocity mode x itself (actuated part); torque mode τ = A x + b
    if ctx.mode == "torque":
        from .tasks.equations_of_motion import torque_map
        At, bt = torque_map(ctx)
        outs += [At, bt]
        out_names += ["A_tau", "b_tau"]
    slots = [s for s, _ in ctx.params.values()]
    syms = [sym for _, sym in ctx.params.values()]
    # expressions may still carry the zero increments of the kinematics: remove them
    outs = [ca.densify(ctx.kin.at_zero(o) if isinstance(o, ca.SX) else ca.SX(o)) for o in outs]
    function = ca.Function("rows", syms, outs, [s.name for s in slots], out_names)
    layout = OutputLayout.of(levels, ctx.n, ctx.mode, robot.n_actuated, spec.control.damping)
    flat, flat_runs, flat_constants = _flat_function(syms, outs, layout, spec.control.damping)
    stack = CompiledStack(
        spec_text=to_text(spec), spec_hash=spec_hash(spec, robot, {"disable": sorted(disable)}), robot=robot.name,
        floating=robot.floating, mode=ctx.mode, dt=ctx.dt, damping=spec.control.damping, n=ctx.n,
        variables=ctx.variables, levels=levels, params=slots, function=function, flat=flat, n_act=robot.n_actuated,
        cells=cells,
        contacts={name: ContactRecord(c.frame, tuple(tuple(float(v) for v in p) for p in c.corners), float(c.mu),
                                      c.force_start, c.wrench, c.size, c.point,
                                      None if c.normal is None else tuple(float(v) for v in c.normal),
                                      getattr(spec.contact(name), "radius", None))
                  for name, c in ctx.contacts.items()},
        references=_references(spec), model_hash=inertia_hash(robot.model),
        inertia_tasks=tuple(inertia_tasks), flat_runs=flat_runs, flat_constants=flat_constants,
        command_limits=_command_limits(spec, robot, ctx.mode),
    )
    return stack


def _command_limits(spec: S.Spec, robot: RobotModel, mode: str) -> dict:
    """Per actuated joint, the tightest acceleration and jerk bounds on a velocity command (see
    :attr:`CompiledStack.command_limits`); {} in torque mode or without such tasks."""
    if mode != "velocity":
        return {}
    import fnmatch
    out: dict[str, list[float]] = {}
    for _, task in spec.tasks():
        kind = {S.AccelerationLimits: "acceleration", S.JerkLimits: "jerk"}.get(type(task))
        if kind is None:
            continue
        bounds = out.setdefault(kind, [float("inf")] * robot.n_actuated)
        for i, name in enumerate(robot.joints):
            if any(fnmatch.fnmatchcase(name, p) for p in task.joints):
                bounds[i] = min(bounds[i], float(task.max))
    return out


def _check_planned(spec: S.Spec, rep: Reporter) -> None:
    """A planned reference replans when the tracking stalls at an active damper row: a stack without
    a damper family would carry an option that never acts."""
    planned = [r for r in spec.references if isinstance(r, S.PlannedTrajectory)]
    if not planned:
        return
    dampers = [t for _, t in spec.tasks() if getattr(FAMILIES[type(t)], "DAMPER", False)]
    if not dampers:
        kinds = sorted(m.TASK.KIND for m in FAMILIES.values() if getattr(m, "DAMPER", False))
        raise rep.fail(planned[0].loc, f"planned reference '{planned[0].name}' replans when the tracking stalls "
                                       f"at an active damper row, and this stack has no damper task",
                       hint=f"add a level with one of {', '.join(kinds)}, or use joint_trajectory(...)")


class RowsEvaluator:
    """One buffer for evaluating a compiled stack's rows, and the views of what it holds.

    Its inputs: each parameter is read from its own slice of :attr:`packed` (column-major), unless
    :meth:`bind` pointed it at another array, which is then read where it lies at every
    evaluation, with no copy (the tick binds pinocchio's data members: M, h, the CoM and its
    Jacobian, frame poses). Its output: every level's rows, the torque map and the normal
    equations, as views overwritten by the next evaluation. A controller keeps its own, so
    controllers that share a compiled stack do not share bound inputs or rows."""

    def __init__(self, stack: "CompiledStack"):
        self.stack = stack
        #: every parameter's value, packed in slot order (column-major): what an unbound parameter is read from
        self.packed = np.zeros(stack.n_params)
        #: the output vector: the constants are written here once, every output of the flat function
        #: into its own run of the rest (:func:`_flat_function`)
        self.out = stack.flat_constants.copy()
        self._buffer, self._trigger = stack.flat.buffer()
        self._slices = [self.packed[a:b] for a, b in (stack.param_offsets[p.name] for p in stack.params)]
        for i, own in enumerate(self._slices):
            self._buffer.set_arg(i, memoryview(own))
        self._bound: dict[int, np.ndarray] = {}      # parameter index -> the array it is read from
        #: how long the last evaluation's compiled function took [s] (the controller's timings)
        self.last_trigger_s = 0.0
        for k, (a, b) in enumerate(stack.flat_runs):
            self._buffer.set_res(k, memoryview(self.out[a:b]))
        out, layout = self.out, stack.layout
        A, lb, ub = layout.view(out, "A"), layout.view(out, "lb"), layout.view(out, "ub")
        eq = np.concatenate(stack._eq) if stack._eq else np.zeros(0, dtype=bool)
        eq.flags.writeable = False      # fixed at compile time
        #: every level's rows as one (A (M×n), lb, ub, eq), see :meth:`CompiledStack.stacked_rows`
        self.stacked = (A, lb, ub, eq)
        #: per level, its rows (views of :attr:`stacked`)
        self.levels = [LevelRows(A[r0:r1], lb[r0:r1], ub[r0:r1], e, lv.hard, lv.name)
                       for lv, r0, r1, e in zip(stack.levels, stack._row_starts, stack._row_starts[1:], stack._eq)]
        self._tau = None
        if layout.has("tau_A"):
            self._tau = (layout.view(out, "tau_A"), layout.view(out, "tau_b"))
        #: the last level's (LᵀL, Lᵀb), see :meth:`CompiledStack.normal_equations`. LᵀL is symmetric,
        #: so its column-major block read row by row is the same matrix (to rounding), and a
        #: C-contiguous one: what DAQP takes without a copy
        self.normal = (layout.view(out, "normal_H"), layout.view(out, "normal_g")) if layout.has("normal_H") else None
        #: R⁻¹ (n×n, upper triangular, C-contiguous) with R⁻ᵀ(LᵀL + ε I)R⁻¹ = I, ε the stack's
        #: damping (:mod:`lexstack.compiler.ldp`); None unless :func:`emits_factor`. Not part of
        #: :meth:`rows_finite`: use it only where :meth:`factor_usable`
        self.factor = layout.view(out, "factor")
        #: with :attr:`factor`, the linear term −R⁻ᵀLᵀb (n,) of the last level's objective in
        #: least-distance form (u = R x: ½‖u‖² + that term · u)
        self.factor_linear = layout.view(out, "factor_linear")
        #: this tick's problem for the hierarchy solver: the same views, refreshed by every evaluation
        normal_fixed = False
        if self.normal is not None:
            block = layout.block("normal_H")
            normal_fixed = not any(a < block.stop and block.start < b for a, b in stack.flat_runs)
        self.problem = TickProblem(self.levels, stack.n, self.stacked, self.normal, self.factor, self.factor_linear,
                                   stack.damping if self.factor is not None else None, layout.view(out, "checks"),
                                   normal_fixed=normal_fixed)

    def slot_view(self, index: int) -> np.ndarray:
        """Parameter ``index``'s own slice of :attr:`packed` (flat, column-major)."""
        return self._slices[index]

    def bindable(self, index: int, array) -> bool:
        """Whether parameter ``index`` can be read from ``array`` in place: float64, its slot's
        size, and laid out column-major in one block (a 1-D array, or a Fortran-ordered matrix of
        the slot's shape)."""
        slot = self.stack.params[index]
        if not isinstance(array, np.ndarray) or array.dtype != np.float64 or array.size != slot.size:
            return False
        if array.ndim == 1:
            return array.flags.c_contiguous
        return array.shape == (slot.rows, slot.cols) and array.flags.f_contiguous

    def bind(self, index: int, array: np.ndarray) -> None:
        """Read parameter ``index`` from ``array`` at every evaluation, in place (see
        :meth:`bindable`; raises ValueError otherwise). The array must keep its memory for as long
        as it is bound — a member of pinocchio's data, updated in place each tick."""
        if not self.bindable(index, array):
            raise ValueError(f"parameter '{self.stack.params[index].name}' cannot be read in place from this array")
        self._buffer.set_arg(index, memoryview(array.ravel(order="K")))
        self._bound[index] = array

    def unbind(self) -> None:
        """Read every parameter from :attr:`packed` again."""
        for i in self._bound:
            self._buffer.set_arg(i, memoryview(self._slices[i]))
        self._bound = {}

    @property
    def bound(self) -> frozenset[int]:
        """The parameters read in place from arrays of their own."""
        return frozenset(self._bound)

    def evaluate(self, p: np.ndarray | None = None) -> list[LevelRows]:
        """Evaluate the rows; ``p``: a packed parameter vector to copy into :attr:`packed` first
        (None: it is already filled). Returns the per-level views, overwritten by the next call."""
        if p is not None:
            self.packed[:] = p
        t0 = time.perf_counter()
        self._trigger()
        self.last_trigger_s = time.perf_counter() - t0
        return self.levels

    def rows_finite(self) -> bool:
        """After an evaluation: :meth:`TickProblem.rows_finite` of :attr:`problem`."""
        return self.problem.rows_finite()

    def factor_usable(self) -> bool:
        """After an evaluation: :meth:`TickProblem.factor_usable` of :attr:`problem`."""
        return self.problem.factor_usable()

    def torque(self, x: np.ndarray) -> np.ndarray:
        """Torque mode: the joint torques τ = A x + b [N·m] (n_act,) of the decision vector x, with
        the torque map of the last evaluation (read in place: no copy of the map)."""
        if self._tau is None:
            raise CompiledStackError("a velocity-mode stack has no torque map")
        tau = self._tau[0].dot(x)
        tau += self._tau[1]
        return tau

    def command_map(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Torque mode: (A, b) with τ = A x + b from the last evaluation; None in velocity mode."""
        if self._tau is None:
            return None
        return self._tau[0].copy(), self._tau[1].copy()


def _flat_function(syms: list[ca.SX], outs: list[ca.SX], layout: OutputLayout,
                   damping: float) -> tuple[ca.Function, list[tuple[int, int]], np.ndarray]:
    """The rows as one output vector of the parameters (one input per parameter slot, its matrix
    read column-major), in the blocks and order of ``layout`` (:class:`OutputLayout`): every
    level's A stacked, every lb, every ub, the torque map's (A, b) if any (``outs`` ends with it,
    after each level's A, lb, ub), the last level's LᵀL and Lᵀb for its rows L x = lb, R⁻¹ for
    LᵀL + ε I = RᵀR (ε = ``damping``) written row by row (vec of R⁻ᵀ) and −R⁻ᵀLᵀb, and the checks.

    Most of that vector is constant (on Talos 14,294 of 18,590 entries: the structural zeros of
    the rows, the selection rows of the posture): the function returns only the rest, as one
    output per run of consecutive non-constant entries (when there are more than MERGE_MIN_RUNS,
    runs at most RUN_GAP constants apart merged, those constants written with them), which the
    evaluation buffer points into the vector where they go. The other constants are written there
    once. Returns (the function, each output's (start, stop) in the vector, the vector of constants
    with 0 elsewhere) — so a tick rewrites almost no constant (on Talos its evaluation 28 -> 16 µs
    with the caches as a tick leaves them)."""
    n_levels = len(layout.row_starts) - 1
    level_outs, rest = outs[:3 * n_levels], outs[3 * n_levels:]
    A_all = ca.vertcat(*level_outs[0::3]) if n_levels else ca.SX.zeros(0, 1)
    # A row by row (vec of Aᵀ): each level's rows, and the rows above the last, are then contiguous
    # row blocks, which the solver's row selections and products read without a copy (a row block
    # of a column-major A is strided: numpy copies it for A.dot(x), ~5x the product's time)
    pieces = {"A": ca.vec(ca.densify(A_all.T)),
              "lb": ca.densify(ca.vertcat(*level_outs[1::3])) if n_levels else ca.SX(0, 1),
              "ub": ca.densify(ca.vertcat(*level_outs[2::3])) if n_levels else ca.SX(0, 1)}
    matrices, bounds = ["A"], ["lb", "ub"]      # blocks that must be finite; blocks with no NaN
    if layout.has("tau_A"):
        pieces["tau_A"], pieces["tau_b"] = (ca.vec(ca.densify(o)) for o in rest)
        matrices.append("tau_A")
        bounds.append("tau_b")
    X = None
    if layout.has("normal_H"):
        # on the sparse L, so the products of its structural zeros are never formed
        L, b = ca.sparsify(level_outs[-3]), level_outs[-2]
        LtL = ca.mtimes(L.T, L)
        Ltb = ca.mtimes(L.T, b)
        pieces["normal_H"], pieces["normal_g"] = ca.vec(ca.densify(LtL)), ca.densify(Ltb)
        matrices += ["normal_H", "normal_g"]
        if layout.has("factor"):
            X = inverse_cholesky_factor(LtL + damping * ca.SX.eye(LtL.size1()))
            pieces["factor"], pieces["factor_linear"] = ca.vec(ca.densify(X.T)), ca.densify(-ca.mtimes(X.T, Ltb))
    # the checks TickProblem.rows_finite and factor_usable read: the sum of every matrix entry (not
    # finite when an entry is not, or when it overflows), the number of NaN bounds (±inf is a bound
    # that bounds nothing) and the factor's check — a few thousand additions in the compiled
    # function instead of passes over the 150 kB of rows in numpy
    every_bound = ca.vertcat(*(pieces[k] for k in bounds))
    checks = [ca.sum1(ca.vertcat(*(pieces[k] for k in matrices))),
              every_bound.numel() - ca.sum1(ca.fabs(every_bound) <= ca.inf)]
    if X is not None:
        checks.append(factor_check(X))
    pieces["checks"] = ca.vertcat(*checks)
    entries = ca.densify(ca.vertcat(*layout.assemble(pieces))).nonzeros()
    variable = np.array([not e.is_constant() for e in entries], dtype=bool)
    constants = np.array([float(e) if e.is_constant() else 0.0 for e in entries])
    starts = np.flatnonzero(variable & ~np.r_[False, variable[:-1]])
    stops = np.flatnonzero(variable & ~np.r_[variable[1:], False]) + 1
    runs = _merged_runs(starts, stops, RUN_GAP if starts.size > MERGE_MIN_RUNS else 0)
    # common subexpressions merged once over all outputs: SX graphs built link by link and edge by
    # edge repeat many (the chance rows over the whole capture point: 494k → 230k instructions)
    outputs = ca.cse([ca.vertcat(*entries[a:b]) for a, b in runs]) if runs else []
    function = ca.Function("rows_flat", list(syms), outputs, [f"p{i}" for i in range(len(syms))],
                           [f"r{k}" for k in range(len(runs))])
    return function, runs, constants


def _merged_runs(starts: np.ndarray, stops: np.ndarray, gap: int) -> list[tuple[int, int]]:
    """Runs [start, stop) of non-constant entries, two runs merged into one when at most ``gap``
    constant entries lie between them (the function then writes those constants too)."""
    runs: list[tuple[int, int]] = []
    for a, b in zip(starts.tolist(), stops.tolist()):
        if runs and a - runs[-1][1] <= gap:
            runs[-1] = (runs[-1][0], b)
        else:
            runs.append((a, b))
    return runs


def _constants_from_json(entries: dict, size: int) -> np.ndarray:
    """The flat function's constant vector from its saved non-zero entries ({index: value})."""
    out = np.zeros(size)
    for i, value in entries.items():
        out[int(i)] = value
    return out


def _references(spec: S.Spec) -> dict:
    """The spec's references as the runtime's records, by name."""
    out = {}
    for r in spec.references:
        if isinstance(r, S.JointTrajectory):
            common = {"waypoints": tuple(WaypointRecord(tuple(w.q), tuple(tuple(j) for j in w.joints), w.duration)
                                         for w in r.waypoints)}
            if isinstance(r, S.JointCycle):
                common.update(speed=r.speed, lead=r.lead, tolerance=r.tolerance)
            if isinstance(r, S.PlannedTrajectory):
                out[r.name] = PlannedRecord(**common, goal=tuple(r.goal), planner=r.planner, stall=r.stall,
                                            progress=r.progress, clearance=r.clearance, budget=r.budget, seed=r.seed,
                                            cycle=r.cycle, memory=r.memory, ahead=r.ahead)
            elif isinstance(r, S.JointCycle):
                out[r.name] = CycleRecord(**common)
            else:
                out[r.name] = TrajectoryRecord(**common)
        elif isinstance(r, S.JointPosture):
            out[r.name] = PostureRecord(tuple(r.q), r.state)
        elif isinstance(r, S.FrameTarget):
            out[r.name] = TargetRecord(tuple(r.position), tuple(r.rpy), r.relative)
    return out


def _without(spec: S.Spec, disable: tuple[str, ...], rep: Reporter) -> S.Spec:
    """The spec without the tasks whose label or kind is in ``disable`` (empty levels dropped)."""
    import dataclasses
    if not disable:
        return spec
    labels = {t.label for _, t in spec.tasks()} | {t.KIND for _, t in spec.tasks()}
    for d in disable:
        if d not in labels:
            from lexstack.dsl.errors import Diagnostic, SourceLoc, suggest
            raise SpecError([Diagnostic(SourceLoc("--disable", 0, 0), f"no task named '{d}' in the spec",
                                        choices=tuple(sorted(labels)), hint=suggest(d, labels))])
    levels = []
    for lv in spec.levels:
        tasks = tuple(t for t in lv.tasks if t.label not in disable and t.KIND not in disable)
        if tasks:
            levels.append(dataclasses.replace(lv, tasks=tasks))
    return dataclasses.replace(spec, levels=tuple(levels))
