"""How well a relaxed Talos tick's answer is defined: the same tick's hierarchy solved three ways.

The states are those of ``benchmarks/talos_vs_placo.py``: a lexstack run of balance-test2, replayed
through a state estimator's noise (seeded). On every ``--every``-th relaxed tick, the tick's own
rows are solved by:

* the controller itself (the least violation of the capture-point level, refined, then the one QP
  with that level frozen: docs/runtime.md, "The relaxed tick");
* the cascade on DAQP, level by level (what a relaxed tick falls back on);
* the cascade on Clarabel (interior point: the reference the property tests compare against).

For each it reports the squared violation of every level, the last level's squared error and the
torque command, and each command's largest difference from Clarabel's [N·m]. Each answer claims the
strict hierarchy; how far their commands lie apart says how much of a relaxed tick's command the
hierarchy fixes and how much the solvers' tolerances choose.

    python benchmarks/relaxed_conditioning.py [--spec talos_robust.stack.yaml] [--every 8] [--json]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from _common import machine_info, noisy_states  # noqa: E402 - this folder's shared helpers

ROOT = Path(__file__).resolve().parents[1]
SPECS = ("talos_robust.stack.yaml", "talos_balance.stack.yaml")


def squared_violations(levels, x) -> list[float]:
    """Per level, ‖A x − proj(A x)‖² of its rows at x."""
    from lexstack.runtime.hqp.rows import violation
    return [float(np.sum(violation(lv, x) ** 2)) for lv in levels]


def compare(spec_name: str, scenario_path: str, every: int) -> dict:
    import lexstack
    from lexstack.runtime.hqp.available import make_backend
    from lexstack.runtime.hqp.cascade import Cascade
    from lexstack.runtime.hqp.rows import prune
    from lexstack.runtime.loading import find_file
    from _common import record_states

    spec_path = str(find_file(spec_name))
    _, robot, compiled, states, _ = record_states(spec_path, scenario_path, False)
    controller = lexstack.load(spec_path, scenario_path)
    damping = controller.solver.damping
    cascades = {"daqp cascade": Cascade(make_backend("daqp"), damping, True),
                "clarabel cascade": Cascade(make_backend("clarabel"), damping, True)}
    ticks, relaxed = [], 0
    for k, (q, v, t) in enumerate(noisy_states(robot, states)):
        step = controller.step(lexstack.RobotState(q, v), time_s=t)
        if step.status.name != "RELAXED":
            continue
        relaxed += 1
        if (relaxed - 1) % every:
            continue
        rows = controller.tick_inputs.rows
        problem = rows.problem
        answers = {"controller": step.x}
        for name, cascade in cascades.items():
            x, _, _ = cascade.solve([prune(lv) for lv in problem.levels], problem.n)
            answers[name] = x
        reference = np.asarray(rows.torque(answers["clarabel cascade"]))
        row = {"tick": k}
        for name, x in answers.items():
            if x is None:
                row[name] = None
                continue
            tau = np.asarray(rows.torque(x))
            row[name] = {"squared_violations": squared_violations(problem.levels, x),
                         "torque_diff_from_clarabel_Nm": round(float(np.abs(tau - reference).max()), 3)}
        ticks.append(row)
    names = [lv.name for lv in compiled.levels]
    summary = {}
    for name in ("controller", "daqp cascade", "clarabel cascade"):
        got = [r[name] for r in ticks if r[name] is not None]
        relaxed_level = [g["squared_violations"][-2] for g in got]
        last = [g["squared_violations"][-1] for g in got]
        diff = [g["torque_diff_from_clarabel_Nm"] for g in got]
        summary[name] = {"ticks": len(got), "median_relaxed_level_sq_violation": float(np.median(relaxed_level)),
                         "median_last_level_sq_error": float(np.median(last)),
                         "median_torque_diff_from_clarabel_Nm": float(np.median(diff)),
                         "max_torque_diff_from_clarabel_Nm": float(np.max(diff))}
    return {"spec": spec_name, "levels": names, "relaxed_ticks": relaxed, "compared": len(ticks),
            "summary": summary, "ticks": ticks}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--spec", action="append", choices=SPECS, help="spec(s) to run (default: both)")
    p.add_argument("--scenario", default=str(ROOT / "specs" / "scenarios" / "balance-test2.yaml"))
    p.add_argument("--every", type=int, default=8, help="compare every N-th relaxed tick (default 8)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    if args.every < 1:
        p.error("--every N: N >= 1")
    from lexstack.runtime.threads import limit_blas_threads
    limit_blas_threads(1)
    report = {"machine": machine_info(), "specs": [compare(s, args.scenario, args.every) for s in args.spec or SPECS]}
    if args.json:
        print(json.dumps(report, indent=1))
        return 0
    for r in report["specs"]:
        print(f"{r['spec']}: {r['compared']} of {r['relaxed_ticks']} relaxed ticks; the relaxed level is "
              f"'{r['levels'][-2]}', the last '{r['levels'][-1]}'")
        print("| solved by | median ‖w‖² of the relaxed level | median last-level ‖e‖² "
              "| torque vs Clarabel, median / max |")
        print("|---|---|---|---|")
        for name, s in r["summary"].items():
            print(f"| {name} | {s['median_relaxed_level_sq_violation']:.2e} | {s['median_last_level_sq_error']:.3g} "
                  f"| {s['median_torque_diff_from_clarabel_Nm']:.1f} / "
                  f"{s['max_torque_diff_from_clarabel_Nm']:.1f} N·m |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
