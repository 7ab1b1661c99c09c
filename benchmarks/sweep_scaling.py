"""Wall time of a balance sweep (both controllers) with one and with two worker processes.

    python benchmarks/sweep_scaling.py [--trials 20] [--scenario specs/scenarios/balance-test1.yaml] [--json]

Reports the wall time per batch, the trials per second, the speed-up of two workers
over one, and the wall time a 100-trial batch would take at the measured rate (or
runs the full 100 with --full).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--trials", type=int, default=20)
    p.add_argument("--spec", default=str(ROOT / "specs" / "talos_robust.stack.yaml"))
    p.add_argument("--scenario", default=str(ROOT / "specs" / "scenarios" / "balance-test1.yaml"))
    p.add_argument("--mass-error", type=float, default=0.1)
    p.add_argument("--com-error", type=float, default=0.01)
    p.add_argument("--full", action="store_true", help="also run a 100-trial batch on two workers")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)

    from lexstack.runtime.sweep import SweepConfig, _prepared, summarize, sweep
    cfg = SweepConfig(args.spec, args.scenario, args.mass_error, args.com_error, codegen=True)
    _prepared(cfg)                      # compile (and build the C) once before timing
    report = {"scenario": Path(args.scenario).stem, "trials": args.trials, "mass_error": args.mass_error,
              "com_error": args.com_error}
    for workers in (1, 2):
        t0 = time.perf_counter()
        rows = sweep(cfg, args.trials, seed=0, workers=workers)
        wall = time.perf_counter() - t0
        report[f"wall_s_{workers}_worker"] = round(wall, 2)
        report[f"summary_{workers}_worker"] = summarize(rows)
    report["speedup_2_over_1"] = round(report["wall_s_1_worker"] / report["wall_s_2_worker"], 3)
    report["projected_100_trials_2_workers_s"] = round(report["wall_s_2_worker"] * 100 / args.trials, 1)
    if args.full:
        t0 = time.perf_counter()
        sweep(cfg, 100, seed=1, workers=2)
        report["measured_100_trials_2_workers_s"] = round(time.perf_counter() - t0, 1)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for k, v in report.items():
            if not k.startswith("summary"):
                print(f"  {k:36s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
