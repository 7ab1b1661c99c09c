"""Monte Carlo sweeps over inertial errors: classic vs robust balance controllers (thesis §3.5).

Each trial samples the errors of the controller's model — per body, mass uniform
within ±X % of the true value and CoM uniform within ±Y per axis (§3.5.1); the
simulator keeps the true (nominal) model — and runs the *same* errors with every
controller of the sweep (``controllers``, from :data:`CONTROLLERS`):

* **robust** — the spec as written, its uncertainty polytopes set to cover the
  trial's errors: the true mass is est / (1 + u), |u| ≤ X, so the polytope's mass
  bound is X / (1 − X) around the estimate; the CoM bound is Y;
* **robust-velocity**, **robust-all** — the same with ``terms velocity`` / ``terms all``
  (the bound also covers the CoM velocity, drift and ω; and the CoM Jacobian on v̇);
* **chance** — the same polytopes as random parameters, ``chance`` rows over the whole
  capture point (``terms all``, as robust-all) at risk :data:`CHANCE_RISK` per edge instead
  of the worst case, with the Gaussian model of the sum (:data:`CHANCE_LAW`);
* **classic** — the same spec with the ``robust`` part of every capture-point task
  removed (eq. 3.2 instead of eqs. 3.3–3.6).

Every controller keeps the spec's capture-point ``horizon`` (eq. 3.2's Δt) except the two over the
whole capture point (robust-all, chance), which look one control period ahead, as the bundled
talos_robust_all and talos_chance specs do: their reserve for the change of v̇ within
``accel_step`` grows with the horizon (s Δt Σ γ ρ), and at 20 ms (the bundled talos_robust's)
it leaves no room in the support polygon at 20 % / 40 mm errors even standing still
(docs/balance.md).

Trials run in local worker processes (``workers``) or on a Dask distributed
cluster (``scheduler``); every worker compiles the stacks once.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from lexstack.dsl.errors import LexstackError

#: the controllers a sweep can compare, in table order
CONTROLLERS = ("classic", "robust", "robust-velocity", "robust-all", "chance")
DEFAULT_CONTROLLERS = ("classic", "robust")
#: the risk per row of the ``chance`` controller, and its law (as the bundled talos_chance spec)
CHANCE_RISK = 0.01
CHANCE_LAW = "gaussian"
CSV_FIELDS = ("trial", "seed", "controller", "mass_error", "com_error", "fell", "fall_time_s", "fall_reason",
              "task_time_s", "task_error_mm", "solver_failures", "fallback_ticks", "relaxed_ticks", "ticks",
              "cp_violated_ticks", "cp_max_violation_mm", "sole_slip_mm", "slipped", "wall_s", "inputs")
#: fields a row of an older lexstack lacks: such a row is measured again by ``reproduce --resume``
_NEWER_FIELDS = ("cp_violated_ticks", "cp_max_violation_mm", "sole_slip_mm", "slipped")


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    spec: str
    scenario: str
    mass_error: float      # relative, e.g. 0.1
    com_error: float       # m, e.g. 0.01
    codegen: bool = False
    backend: str = "daqp"
    physics_dt: float | None = None
    controllers: tuple[str, ...] = DEFAULT_CONTROLLERS


class SweepError(LexstackError, ValueError):
    """Sweep settings that cannot give a meaningful comparison."""


def inputs_digest(spec: str, scenario: str) -> str:
    """A content hash (16 hex digits of SHA-256) of the spec and scenario files a sweep reads.

    Every row of a sweep carries it (CSV column ``inputs``), so ``reproduce --resume`` reuses a
    row only if it was measured on the same files. Code changes of lexstack itself are not in it."""
    import hashlib
    from lexstack.runtime.loading import find_file
    h = hashlib.sha256()
    for path in (find_file(spec), find_file(scenario)):
        data = Path(path).read_bytes()
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()[:16]


def polytope_mass_bound(mass_error: float) -> float:
    """The relative mass bound X / (1 − X) of a polytope around the estimate that contains the
    truth when the estimate is off by at most ``mass_error`` = X of the true mass.

    Raises :class:`SweepError` when the bound leaves the range the spec language allows
    (a bound of 100 % or more admits non-positive link masses)."""
    from lexstack.dsl import spec as S
    from lexstack.dsl.schema import params_of
    maximum = next(p.maximum for f, p in params_of(S.Polytope) if f.name == "mass")
    largest = maximum / (1.0 + maximum)
    if not 0.0 <= mass_error <= largest:
        raise SweepError(f"mass error {mass_error:.3g} ({mass_error:.1%}) is out of range: the robust polytope "
                         f"around the estimate needs ±X/(1 − X) of its mass, which must stay ≤ {maximum:.0%} for "
                         f"positive vertex masses; use a mass error from 0 % to {largest:.1%}")
    return mass_error / (1.0 - mass_error)


def parse_controllers(text: str) -> tuple[str, ...]:
    """``classic,robust,...`` as a tuple in :data:`CONTROLLERS` order; :class:`SweepError` for an
    unknown or repeated name."""
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in CONTROLLERS]
    if unknown or not names:
        raise SweepError(f"unknown controller {', '.join(repr(n) for n in unknown) or '(none given)'}; "
                         f"valid: {', '.join(CONTROLLERS)}")
    if len(set(names)) != len(names):
        raise SweepError(f"controller listed twice in '{text}'")
    return tuple(c for c in CONTROLLERS if c in names)


def controller_specs(spec, mass_error: float, com_error: float,
                     controllers: tuple[str, ...] = DEFAULT_CONTROLLERS) -> dict:
    """{controller: spec} for a sweep row (see the module docstring)."""
    from lexstack.dsl import spec as S
    robust_tasks = [t for _, t in spec.tasks() if isinstance(t, S.CapturePoint) and t.robust]
    if not robust_tasks:
        raise SweepError("the spec has no robust capture_point task to compare with its classic version")
    if not com_error >= 0.0:
        raise SweepError(f"CoM error {com_error:g} m must be ≥ 0")
    mass_bound = polytope_mass_bound(mass_error)
    polys = tuple(dataclasses.replace(p, mass=mass_bound, com=com_error if not p.vertices else 0.0)
                  for p in spec.uncertainties)

    def with_capture_point(uncertainties, changes):
        levels = []
        for lv in spec.levels:
            tasks = tuple(dataclasses.replace(t, **changes(t)) if isinstance(t, S.CapturePoint) and t.robust else t
                          for t in lv.tasks)
            levels.append(dataclasses.replace(lv, tasks=tasks))
        return dataclasses.replace(spec, levels=tuple(levels), uncertainties=uncertainties)
    variants = {
        "classic": lambda: with_capture_point((), changes=lambda t: {"robust": (), "terms": "position"}),
        "robust": lambda: dataclasses.replace(spec, uncertainties=polys),
        "robust-velocity": lambda: with_capture_point(polys, changes=lambda t: {"terms": "velocity"}),
        "robust-all": lambda: with_capture_point(polys, changes=lambda t: {"terms": "all", "horizon": None}),
        "chance": lambda: with_capture_point(polys, changes=lambda t: {"chance": t.robust, "robust": (),
                                                                        "terms": "all", "risk": CHANCE_RISK,
                                                                        "law": CHANCE_LAW, "horizon": None}),
    }
    return {name: variants[name]() for name in controllers}


# -- worker side -------------------------------------------------------------------------------
_WORKER_CACHE: dict = {}


def _prepared(cfg: SweepConfig):
    """(scenario, robot, {controller: compiled}) for this process, compiled once."""
    key = cfg
    if key not in _WORKER_CACHE:
        from lexstack.dsl.errors import read_source
        from lexstack.dsl.scenario import apply_overrides, load_scenario
        from lexstack.runtime.loading import find_file, load_any_spec, prepare
        spec = load_any_spec(cfg.spec)
        scenario_path = find_file(cfg.scenario)
        scenario = load_scenario(scenario_path)
        spec = apply_overrides(spec, scenario, read_source(scenario_path))
        compiled = {}
        robot = None
        for name, s in controller_specs(spec, cfg.mass_error, cfg.com_error, cfg.controllers).items():
            _, _, robot, comp = prepare(s, None, (), cfg.codegen)
            compiled[name] = comp
        _WORKER_CACHE[key] = (scenario, robot, compiled)
    return _WORKER_CACHE[key]


def check_sweep(cfg: SweepConfig) -> None:
    """Refuse a sweep row that cannot say anything about its bounds (:class:`SweepError`):
    errors a controller's polytopes do not cover (links in no polytope, CoM errors outside a
    polytope given by vertices), or polytopes so wide that a controller's capture-point rows
    cannot be kept at the scenario's initial state with the true model — its first tick, from
    standing still, already relaxes them (at 45 % mass error the polytope is ±82 %)."""
    from lexstack.compiler.resolve import errors_outside_polytopes
    from lexstack.dsl.errors import read_source
    from lexstack.dsl.scenario import apply_overrides, load_scenario
    from lexstack.runtime.controller import Controller, RobotState, StepStatus
    from lexstack.runtime.loading import find_file, load_any_spec
    from lexstack.runtime.loop import Simulation
    scenario, robot, compiled = _prepared(cfg)
    path = find_file(cfg.scenario)
    spec = apply_overrides(load_any_spec(cfg.spec), load_scenario(path), read_source(path))
    specs = controller_specs(spec, cfg.mass_error, cfg.com_error, cfg.controllers)
    for name in cfg.controllers:
        if name == "classic":
            continue
        outside = errors_outside_polytopes(specs[name], robot, cfg.mass_error, cfg.com_error)
        if outside:
            raise SweepError(f"controller '{name}': {outside[0][1]}")
        q0 = Simulation.initial_configuration_of(robot, scenario)
        with Controller(compiled[name], robot, scenario=scenario, solver=cfg.backend) as ctl:
            step = ctl.step(RobotState(q0, np.zeros(robot.nv)))
        cp = {t.label for lv in compiled[name].levels for t in lv.tasks if t.kind == "capture_point"}
        broken = [r for r in step.relaxed_rows if r.split("[")[0] in cp and "[edge" in r]
        if broken or step.status in (StepStatus.FAILED, StepStatus.FALLBACK):
            bound = polytope_mass_bound(cfg.mass_error)
            raise SweepError(
                f"controller '{name}' at mass error {cfg.mass_error:.1%}, CoM error {cfg.com_error * 1000:g} mm: "
                f"its polytopes (±{bound:.0%} mass around the estimate) make the capture-point rows "
                f"unsatisfiable at the initial state with the true model — the first tick, standing still, "
                f"{'relaxes ' + ', '.join(broken[:3]) if broken else 'is ' + step.status.value} — so every trial "
                f"would run without its bound; use smaller errors")


def trial_seed(base_seed: int, trial: int) -> int:
    return (base_seed * 1_000_003 + trial * 7919) % (2**31 - 1)


_BLAS_LIMITED = False


def run_trial(cfg: SweepConfig, trial: int, base_seed: int, controller: str) -> dict:
    """One trial of one controller; returns a CSV row."""
    global _BLAS_LIMITED
    if not _BLAS_LIMITED:            # once per process: forked pool workers and Dask workers alike
        # (their BLAS is already loaded: an environment variable would be too late)
        from lexstack.runtime.threads import limit_blas_threads
        limit_blas_threads(1)
        _BLAS_LIMITED = True
    from lexstack.runtime.loading import sample_model_errors
    from lexstack.runtime.loop import RunOptions, Simulation
    scenario, robot, compiled = _prepared(cfg)
    seed = trial_seed(base_seed, trial)
    me, ce = sample_model_errors(robot, cfg.mass_error, cfg.com_error, seed)
    t0 = time.perf_counter()
    sim = Simulation(compiled[controller], robot, scenario,
                     RunOptions(backend=cfg.backend, clearance=False, detailed_log=False, mass_errors=me,
                                com_errors=ce, physics_dt=cfg.physics_dt),
                     world=_trial_world(cfg, controller, compiled[controller], robot, scenario))
    s = sim.run().summary
    return {"trial": trial, "seed": seed, "controller": controller, "mass_error": cfg.mass_error,
            "com_error": cfg.com_error, "fell": bool(s.get("fell")), "fall_time_s": s.get("fall_time_s"),
            "fall_reason": s.get("fall_reason"), "task_time_s": s.get("task_time_s"),
            "task_error_mm": s.get("task_error_mm"), "solver_failures": s["solver_failures"],
            "fallback_ticks": s["fallback_ticks"], "relaxed_ticks": s["relaxed_ticks"], "ticks": s["ticks"],
            "cp_violated_ticks": s["capture_point_violated_ticks"],
            "cp_max_violation_mm": round(s["capture_point_max_violation_m"] * 1000, 3),
            "sole_slip_mm": s["sole_slip_mm"], "slipped": s["slipped"],
            "wall_s": round(time.perf_counter() - t0, 3)}


_WORKER_WORLDS: dict = {}


def _trial_world(cfg: SweepConfig, controller: str, compiled, robot, scenario):
    """A world for one trial: the MuJoCo scene is compiled once per process and controller (about
    0.1 s for Talos), and each trial gets new simulation data. The trials' model errors are the
    controller's; the simulator's model is the same in every trial."""
    key = (cfg, controller)
    template = _WORKER_WORLDS.get(key)
    if template is None:
        from lexstack.runtime.world import build_world
        template = _WORKER_WORLDS[key] = build_world(robot, compiled, scenario, cfg.physics_dt)
    return template.fresh()


def _run_trial_packed(packed):
    return run_trial(*packed)


# -- driver side ---------------------------------------------------------------------------------
def sweep(cfg: SweepConfig, trials: int, seed: int = 0, workers: int | None = None, scheduler: str | None = None,
          progress=None, first_trial: int = 0) -> list[dict]:
    """All trials of every controller of ``cfg``; rows ordered by (trial, controller)."""
    check_sweep(cfg)
    jobs = [(cfg, first_trial + i, seed, c) for i in range(trials) for c in cfg.controllers]
    rows: list[dict] = []
    if scheduler is not None:
        from distributed import Client, as_completed
        with Client(scheduler) as client:
            futures = [client.submit(run_trial, *job, pure=False) for job in jobs]
            for fut in as_completed(futures):
                rows.append(fut.result())
                if progress:
                    progress(len(rows), len(jobs))
    else:
        workers = workers if workers is not None else max(1, (os.cpu_count() or 1))
        _prepared(cfg)          # compile once here; forked workers inherit the compiled stacks
        if workers <= 1:
            for job in jobs:
                rows.append(run_trial(*job))
                if progress:
                    progress(len(rows), len(jobs))
        else:
            import multiprocessing as mp
            ctx = mp.get_context("fork" if hasattr(os, "fork") else "spawn")
            with ctx.Pool(workers, maxtasksperchild=None) as pool:
                for row in pool.imap_unordered(_run_trial_packed, jobs, chunksize=1):
                    rows.append(row)
                    if progress:
                        progress(len(rows), len(jobs))
    digest = inputs_digest(cfg.spec, cfg.scenario)
    for r in rows:
        r["inputs"] = digest
    rows.sort(key=lambda r: (r["trial"], cfg.controllers.index(r["controller"])))
    return rows


def bound_held(row: dict) -> bool:
    """Whether a trial's capture-point bound held on every tick: no command relaxed a capture-point
    row (beyond 1 µm) and no tick fell back to the safe command (which obeys no row)."""
    return row["cp_violated_ticks"] == 0 and row["fallback_ticks"] == 0


def summarize(rows: list[dict]) -> dict:
    """Per controller: falls [%], mean task time [s] and task error [mm] of the trials that did not
    fall; the share of all ticks on which the command relaxed a capture-point row [%] and the
    largest such violation [mm]; the trials in which the bound held throughout (:func:`bound_held`);
    the trials in which a sole slid more than 5 mm before any fall."""
    out = {}
    for c in dict.fromkeys(r["controller"] for r in rows):
        rs = [r for r in rows if r["controller"] == c]
        if not rs:
            continue
        ok = [r for r in rs if not r["fell"]]
        ticks = sum(r["ticks"] for r in rs)
        out[c] = {
            "trials": len(rs),
            "falls_pct": round(100.0 * sum(r["fell"] for r in rs) / len(rs), 2),
            "task_time_s": round(float(np.mean([r["task_time_s"] for r in ok])), 3) if ok else None,
            "task_error_mm": round(float(np.mean([r["task_error_mm"] for r in ok])), 2) if ok else None,
            "solver_failures": int(sum(r["solver_failures"] for r in rs)),
            "fallback_ticks": int(sum(r["fallback_ticks"] for r in rs)),
            "cp_violated_pct": round(100.0 * sum(r["cp_violated_ticks"] for r in rs) / ticks, 2) if ticks else None,
            "cp_max_violation_mm": round(max(r["cp_max_violation_mm"] for r in rs), 2),
            "bound_held_trials": sum(bound_held(r) for r in rs),
            "slips": sum(bool(r["slipped"]) for r in rs),
            "max_slip_mm": round(max(r["sole_slip_mm"] for r in rs), 2),
        }
    return out


def table_rows(results: list[tuple], controllers: tuple[str, ...] = DEFAULT_CONTROLLERS) -> str:
    """Markdown in the layout of Tables 3.3 / 3.4, one row per (test, mass error, CoM error) and
    three columns per controller: ``results`` items are (test, mass, com, summary, wall) with
    test and wall optional (None leaves the column out)."""
    with_test = any(r[0] is not None for r in results)
    with_wall = any(r[4] is not None for r in results)
    head = (["test"] if with_test else []) + ["max mass error", "max CoM error"]
    for c in controllers:
        head += [f"{c} falls", f"{c} time s", f"{c} err mm"]
    head += ["wall"] if with_wall else []
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]

    def f(v, nd=2):
        return "—" if v is None else (f"{v:.{nd}f}" if isinstance(v, float) else str(v))
    for test, mass, com, s, wall in results:
        cells = ([str(test)] if with_test else []) + [f"{mass * 100:g} %", f"{com * 1000:g} mm"]
        for c in controllers:
            r = s.get(c, {})
            falls = r.get("falls_pct")
            cells += [f"{falls:.0f} %" if falls is not None else "—", f(r.get("task_time_s")),
                      f(r.get("task_error_mm"), 0)]
        cells += [wall or "—"] if with_wall else []
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def bound_table_rows(results: list[tuple], controllers: tuple[str, ...] = DEFAULT_CONTROLLERS) -> str:
    """Markdown, one row per (test, mass error, CoM error) as :func:`table_rows`, and per controller
    what its capture-point bound held: ticks with a relaxed row [% of all ticks], the largest
    violation [mm], trials with the bound held throughout, and trials with a slip."""
    with_test = any(r[0] is not None for r in results)
    head = (["test"] if with_test else []) + ["max mass error", "max CoM error"]
    for c in controllers:
        head += [f"{c} relaxed ticks", f"{c} max viol. mm", f"{c} held", f"{c} slips"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for test, mass, com, s, _ in results:
        cells = ([str(test)] if with_test else []) + [f"{mass * 100:g} %", f"{com * 1000:g} mm"]
        for c in controllers:
            r = s.get(c)
            if r is None:
                cells += ["—"] * 4
                continue
            cells += [f"{r['cp_violated_pct']:.1f} %", f"{r['cp_max_violation_mm']:.1f}",
                      f"{r['bound_held_trials']}/{r['trials']}", str(r["slips"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_csv(path: str | Path, rows: list[dict]) -> None:
    with Path(path).open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        w.writeheader()
        for r in rows:
            w.writerow({k: r.get(k) for k in CSV_FIELDS})


_CSV_INT = ("trial", "seed", "solver_failures", "fallback_ticks", "relaxed_ticks", "ticks", "cp_violated_ticks")
_CSV_FLOAT = ("mass_error", "com_error", "fall_time_s", "task_time_s", "task_error_mm", "wall_s",
              "cp_max_violation_mm", "sole_slip_mm")


def read_csv(path: str | Path) -> list[dict]:
    """Rows written by :func:`write_csv`, with their types restored (empty cells become None)."""
    rows = []
    with Path(path).open(newline="") as fh:
        for raw in csv.DictReader(fh):
            row = {}
            for k in CSV_FIELDS:
                v = raw.get(k)
                if v is None or v == "":
                    row[k] = None
                elif k in _CSV_INT:
                    row[k] = int(v)
                elif k in _CSV_FLOAT:
                    row[k] = float(v)
                elif k in ("fell", "slipped"):
                    row[k] = v == "True"
                else:
                    row[k] = v
            rows.append(row)
    return rows


def finished_rows(path: Path, trials: int, seed: int, mass_error: float, com_error: float,
                  controllers: tuple[str, ...], inputs: str) -> dict[str, list[dict]]:
    """{controller: its rows} of a previous run of this sweep row, for each of ``controllers`` whose
    rows in ``path`` are all there: trials 0..trials-1 with the per-trial seeds of ``seed``, the
    same error bounds and the same input files (``inputs``, see :func:`inputs_digest`).

    A missing or unreadable file gives {}; a controller with any row missing or different is left
    out, so a resumed run measures it again and keeps the others."""
    if not path.is_file():
        return {}
    try:
        rows = read_csv(path)
    except (OSError, ValueError, csv.Error):
        return {}
    out = {}
    for c in controllers:
        rs = [r for r in rows if r["controller"] == c]
        expected = {(i, trial_seed(seed, i)) for i in range(trials)}
        if (len(rs) == trials and {(r["trial"], r["seed"]) for r in rs} == expected
                and all(r["inputs"] == inputs and math.isclose(r["mass_error"], mass_error)
                        and math.isclose(r["com_error"], com_error)
                        and all(r[k] is not None for k in _NEWER_FIELDS) for r in rs)):
            out[c] = rs
    return out


# -- CLI ----------------------------------------------------------------------------------------
def _mass_error(text: str) -> float:
    import argparse
    from lexstack.dsl.units import FRACTION
    value = _quantity(text, FRACTION)
    try:
        polytope_mass_bound(value)
    except SweepError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return value


def _length(text: str) -> float:
    import argparse
    from lexstack.dsl.units import LENGTH
    value = _quantity(text, LENGTH)
    if value < 0:
        raise argparse.ArgumentTypeError(f"'{text}' must be ≥ 0")
    return value


def _quantity(text: str, dim) -> float:
    import argparse
    import re
    from lexstack.dsl.units import UnitError, to_si
    m = re.fullmatch(r"\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(\S*)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number with a unit")
    try:
        return to_si(float(m.group(1)), m.group(2) or None, dim)
    except UnitError as exc:
        raise argparse.ArgumentTypeError(f"{exc}; {exc.expected}") from None


def _progress(total: int, enabled: bool, desc: str):
    if not enabled:
        return None, None
    from tqdm import tqdm
    import sys
    bar = tqdm(total=total, desc=desc, unit="trial", file=sys.stderr, leave=False)

    def update(k, n):
        bar.update(k - bar.n)
    return bar, update


def _controllers(args) -> tuple[str, ...]:
    try:
        return parse_controllers(args.controllers)
    except SweepError as exc:
        from lexstack.runtime.usage import UsageError
        raise UsageError(str(exc)) from None


def cmd_sweep(args) -> int:
    controllers = _controllers(args)
    cfg = SweepConfig(args.spec, args.scenario, args.mass_error, args.com_error, args.codegen, args.solver,
                      controllers=controllers)
    t0 = time.perf_counter()
    bar, update = _progress(len(controllers) * args.trials, not args.no_progress, Path(args.scenario).stem)
    try:
        rows = sweep(cfg, args.trials, args.seed, args.workers, args.scheduler, update)
    except SweepError as exc:
        from lexstack.runtime.usage import UsageError
        raise UsageError(str(exc)) from None
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    if args.csv:
        write_csv(args.csv, rows)
    s = summarize(rows)
    if args.json:
        print(json.dumps({**s, "mass_error": args.mass_error, "com_error": args.com_error, "seed": args.seed,
                          "wall_s": round(wall, 2), "workers": args.workers, "scheduler": args.scheduler,
                          "controllers": list(controllers)}, indent=2))
    else:
        print(f"{args.trials} trials of {Path(args.scenario).stem}, controllers {', '.join(controllers)}, "
              f"in {wall:.1f} s")
        print(table_rows([(None, args.mass_error, args.com_error, s, None)], controllers))
        print()
        print(bound_table_rows([(None, args.mass_error, args.com_error, s, None)], controllers))
    return 0


REPRODUCE_ROWS = ((0.10, 0.010), (0.10, 0.020), (0.10, 0.040), (0.20, 0.010), (0.20, 0.020), (0.20, 0.040))
REPRODUCE_TESTS = (("balance-test1", 1, "3.3"), ("balance-test2", 2, "3.4"))


def cmd_reproduce(args) -> int:
    from lexstack.runtime.loading import bundled_specs_dir
    controllers = _controllers(args)
    root = bundled_specs_dir()
    spec = str(root / "talos_robust.stack.yaml")
    out_dir = Path(args.output)
    trials_dir = out_dir / "balance-trials"
    trials_dir.mkdir(parents=True, exist_ok=True)
    results = []
    reused = partly = 0
    t_all = time.perf_counter()
    for test, number, _ in REPRODUCE_TESTS:
        scenario = str(root / "scenarios" / f"{test}.yaml")
        for mass, com in REPRODUCE_ROWS:
            cfg = SweepConfig(spec, scenario, mass, com, args.codegen, controllers=controllers)
            t0 = time.perf_counter()
            csv_path = trials_dir / f"{test}_m{int(mass * 100)}_c{int(round(com * 1000))}.csv"
            done = (finished_rows(csv_path, args.trials, args.seed, mass, com, controllers,
                                  inputs_digest(spec, scenario)) if args.resume else {})
            missing = tuple(c for c in controllers if c not in done)
            if not missing:
                reused += 1
                how = "reused"
                rows = [r for c in controllers for r in done[c]]
            else:
                bar, update = _progress(len(missing) * args.trials, not args.no_progress,
                                        f"{test} {mass:.0%} {com * 1000:g} mm")
                try:
                    rows = sweep(dataclasses.replace(cfg, controllers=missing), args.trials, args.seed,
                                 args.workers, args.scheduler, update)
                finally:
                    if bar is not None:
                        bar.close()
                rows += [r for c in done for r in done[c]]
                rows.sort(key=lambda r: (r["trial"], controllers.index(r["controller"])))
                write_csv(csv_path, rows)
                how = f"{time.perf_counter() - t0:.0f} s" + (f", {', '.join(done)} reused" if done else "")
                partly += bool(done)
            s = summarize(rows)
            results.append((number, mass, com, s, how))
            falls = ", ".join(f"{c} {s[c]['falls_pct']:.0f} %" for c in controllers)
            print(f"{test} mass {mass:.0%} CoM {com * 1000:g} mm: falls {falls} ({how})", flush=True)
    tables = ", ".join(f"test {n} = {name} (thesis Table {t})" for name, n, t in REPRODUCE_TESTS)
    text = ["# Balance under inertial uncertainty — measured tables", "",
            f"Produced by `lexstack reproduce balance --controllers {','.join(controllers)} --trials {args.trials} "
            f"--seed {args.seed}" + (f" --workers {args.workers}" if args.workers else "")
            + (" --codegen" if args.codegen else "") + f"` in {(time.perf_counter() - t_all) / 60:.0f} min"
            + (f" ({reused} of {len(results)} rows reused from an interrupted run, `--resume`)" if reused else "")
            + (f" ({partly} of {len(results)} rows measured in part: the controllers named reused in the wall "
               "column come from an earlier run, `--resume`, and the wall is the time of the others)" if partly else "")
            + f". {tables}. Each row: {args.trials} trials, the same sampled errors for every controller; "
            "falls in % of the trials, task time [s] and task error [mm] averaged over the trials that did not "
            f"fall; wall: the row's time with {args.workers or os.cpu_count()} worker(s), all controllers.", "",
            table_rows(results, controllers), "",
            "## What the capture-point bound held", "",
            "Per controller: the ticks on which the command relaxed a capture-point row (the balance level "
            "had no solution that kept every row, so the hierarchy kept the least violation), in % of all "
            "ticks of the row's trials; the largest violation of a row by a command [mm of capture point]; "
            "the trials in which the bound held on every tick (no relaxed row, no fallback); the trials in "
            "which a sole slid more than 5 mm on the floor before any fall (the floor's friction is each "
            "sole's mu). A trial that did not fall with relaxed rows was not kept up by its bound: it stood "
            "because the truth had more room than the relaxed rows.", "",
            bound_table_rows(results, controllers), ""]
    md = out_dir / "balance-tables.md"
    md.write_text("\n".join(text), encoding="utf-8")
    print(f"tables written to {md}")
    return 0


def register(sub) -> None:
    s = sub.add_parser("sweep", help="Monte Carlo over inertial errors: classic vs robust capture-point balance "
                       "(and the robust-velocity, robust-all and chance variants)")
    s.add_argument("spec", metavar="SPEC", help="a spec with a robust capture_point task")
    s.add_argument("--scenario", required=True, metavar="FILE")
    s.add_argument("--trials", type=int, default=100)
    s.add_argument("--mass-error", type=_mass_error, default=0.1, metavar="X%", help="e.g. 10%%")
    s.add_argument("--com-error", type=_length, default=0.01, metavar="Ymm", help="e.g. 10mm")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    s.add_argument("--scheduler", metavar="ADDRESS", help="run on a Dask distributed cluster, e.g. tcp://host:8786")
    s.add_argument("--csv", metavar="OUT.csv", help="one row per trial and controller")
    s.add_argument("--solver", default="daqp", choices=("daqp", "clarabel"))
    s.add_argument("--codegen", action="store_true")
    s.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS), metavar="LIST",
                   help=f"comma-separated, from {', '.join(CONTROLLERS)} (default: classic,robust)")
    s.add_argument("--json", action="store_true")
    s.add_argument("--no-progress", action="store_true")
    s.set_defaults(func=cmd_sweep)

    r = sub.add_parser("reproduce", help="reproduce the thesis' experiments (balance: Tables 3.3 and 3.4)")
    r.add_argument("experiment", choices=("balance",))
    r.add_argument("--trials", type=int, default=100)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--workers", type=int, default=None)
    r.add_argument("--scheduler", metavar="ADDRESS")
    r.add_argument("--output", default="docs", metavar="DIR")
    r.add_argument("--codegen", action="store_true")
    r.add_argument("--controllers", default=",".join(DEFAULT_CONTROLLERS), metavar="LIST",
                   help=f"comma-separated, from {', '.join(CONTROLLERS)} (default: classic,robust)")
    r.add_argument("--resume", action="store_true",
                   help="reuse the controllers of a row whose CSV in DIR already holds every trial (same seed, "
                   "same spec and scenario files); measure only the others")
    r.add_argument("--no-progress", action="store_true")
    r.set_defaults(func=cmd_reproduce)
