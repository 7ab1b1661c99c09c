"""`lexstack bench`: per-tick timing of a compiled stack in a scenario (never a timed test).

Times reported per control tick, in microseconds: ``evaluate`` (filling the
parameters and evaluating the compiled function), ``solve`` (the hierarchy), and
``total`` (both plus applying the command; physics excluded), as median and p99,
plus the raw QP backend time and the overhead ratio total / raw solver time, and the time of
one backend call on the tick's whole QP from nothing (every row, H, no screening or warm start:
the problem as a user would hand it to the solver) with the ratio total / that.
"""
from __future__ import annotations

import time

import numpy as np

from lexstack.runtime.noise import ESTIMATOR, StateNoise

#: scenario used by `lexstack bench` when none is given, by robot model
DEFAULT_BENCH_SCENARIO = {"ur5": "ur5-test1.yaml", "talos": "balance-test2.yaml"}


def bench_stack(spec_path: str, scenario_path: str | None = None, ticks: int | None = None, backend: str = "daqp",
                codegen: bool = False, repeats: int = 1, state_noise: "StateNoise | None" = ESTIMATOR) -> dict:
    """Time the tick over ``repeats`` simulated runs (the module docstring), the controller reading
    the state through ``state_noise`` (default a good estimator's; None: the simulation's exact
    state). Returns the report (a dict of JSON values)."""
    from lexstack.runtime.loading import bundled_specs_dir, find_file, load_any_spec, prepare
    from lexstack.runtime.loop import RunOptions, Simulation

    spec_path = str(find_file(spec_path))
    if scenario_path is None:
        spec = load_any_spec(spec_path)
        robot_name = spec.robot.model
        default = DEFAULT_BENCH_SCENARIO.get(robot_name)
        if default is not None:
            scenario_path = str(bundled_specs_dir() / "scenarios" / default)
    spec, scenario, robot, compiled = prepare(spec_path, scenario_path, (), codegen)
    samples = {"evaluate": [], "solve": [], "total": [], "qp": [], "pack": [], "cpu": []}
    n_ticks = 0
    qp_solves = []
    statuses: dict[str, int] = {}
    for _ in range(repeats):
        sim = Simulation(compiled, robot, scenario, RunOptions(backend=backend, clearance=False,
                                                               state_noise=state_noise))
        duration = ticks * compiled.dt if ticks is not None else None
        res = sim.run(duration)
        log = res.log
        samples["evaluate"].append(log["t_eval"])
        samples["pack"].append(log["t_pack"])
        samples["solve"].append(log["t_solve"])
        samples["total"].append(log["t_total"])
        samples["cpu"].append(log["cpu"])
        qp_solves.append(log["qp_solves"])
        n_ticks += len(log["t"])
        for key in ("relaxed_ticks", "fallback_ticks", "solver_failures"):
            if key in res.summary:
                statuses[key] = statuses.get(key, 0) + int(res.summary[key])
    report: dict = {"spec": spec_path, "scenario": scenario_path, "robot": robot.name, "mode": compiled.mode,
                    "solver": backend, "codegen": bool(compiled.codegen_library), "ticks": n_ticks,
                    "state_noise": state_noise.describe() if state_noise is not None else "none (the simulation's "
                                                                                         "exact state)",
                    "variables": compiled.n, "rows": [lv.n_rows for lv in compiled.levels], **statuses}
    for name in ("pack", "evaluate", "solve", "total", "cpu"):
        a = np.concatenate(samples[name]) * 1e6
        report[f"{name}_median_us"] = round(float(np.median(a)), 2)
        report[f"{name}_p99_us"] = round(float(np.percentile(a, 99)), 2)
        report[f"{name}_max_us"] = round(float(a.max()), 2)
    report["qp_solves_per_tick"] = round(float(np.mean(np.concatenate(qp_solves))), 3)
    raw = _qp_call_time(compiled, robot, scenario, backend)
    report["raw_qp_median_us"] = round(raw * 1e6, 2)
    report["overhead_ratio"] = round(report["total_median_us"] / max(raw * 1e6, 1e-9), 2)
    whole = _qp_call_time(compiled, robot, scenario, backend, whole=True)
    report["whole_qp_median_us"] = round(whole * 1e6, 2)
    report["whole_qp_ratio"] = round(report["total_median_us"] / max(whole * 1e6, 1e-9), 2)
    return report


def _qp_call_time(compiled, robot, scenario, backend: str, whole: bool = False) -> float:
    """Median time of the backend QP calls alone, on the problems of a short replay: the tick's
    own calls, or with ``whole`` its one QP whole and from nothing (every row above the last level,
    H = LᵀL + εI: no screening, no least-distance form, no warm start)."""
    from lexstack.runtime import hqp
    from lexstack.runtime.loop import RunOptions, Simulation

    calls = []
    solver_cls = hqp.BACKENDS[backend]

    class Timed(solver_cls):
        def solve(self, *a, **kw):
            t0 = time.perf_counter()
            out = super().solve(*a, **kw)
            calls.append(time.perf_counter() - t0)
            return out

        def solve_ldp(self, *a, **kw):      # the least-distance QPs of a stack that returns its factor
            t0 = time.perf_counter()
            out = super().solve_ldp(*a, **kw)
            calls.append(time.perf_counter() - t0)
            return out

        def definite_solver(self, eq):      # a small problem's one QP a tick (HQPSolver._direct_qp)
            definite = super().definite_solver(eq)

            def timed(*a):
                t0 = time.perf_counter()
                out = definite(*a)
                calls.append(time.perf_counter() - t0)
                return out
            return timed

    sim = Simulation(compiled, robot, scenario, RunOptions(backend=backend, clearance=False))
    timed = Timed()
    if whole:
        timed.least_distance = False
        sim.controller.solver.screening = False
    sim.controller.solver.backend = timed
    sim.run(min(scenario.duration if scenario else 2.0, 400 * compiled.dt))
    if not calls:
        return float("nan")
    # per tick: the sum of its QP calls; approximate with median call × calls per tick
    return float(np.median(calls))
