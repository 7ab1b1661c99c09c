"""The UR5 skin stack on readings that behave like a real skin's: seeded noise, dropouts (read as
nothing seen) and lag on the simulated rangefinders (a scenario's ``skin_models``), in the MuJoCo
run of ur5-test1, ur5-test2 and the detour. Per run: the closest true distance (the rangefinders
before the effects), the ticks on which it was more than 5 mm inside the damper's d_min, the
statuses, the returns dropped and the final joint error.

    python benchmarks/skin_realism.py [--spec ur5_skin.stack] [--json out.json]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np

from lexstack.dsl import scenario as SC
from lexstack.dsl import spec as S
from lexstack.runtime.loading import bundled_specs_dir, prepare
from lexstack.runtime.loop import RunOptions, Simulation

#: (label, noise [m], dropout, lag [control ticks]) — the rows of the table
EFFECTS = (("perfect", 0.0, 0.0, 0), ("lag 3 ticks", 0.0, 0.0, 3), ("Gaussian σ 5 mm", 0.005, 0.0, 0),
           ("5 % dropouts", 0.0, 0.05, 0), ("σ 2 mm, 2 % dropouts, lag 2", 0.002, 0.02, 2),
           ("σ 5 mm, 5 % dropouts, lag 3", 0.005, 0.05, 3))
SCENARIOS = ("ur5-test1.yaml", "ur5-test2.yaml", "ur5-detour.yaml")
#: how far inside d_min a tick counts [m]
INSIDE = 0.005


def damper_d_min(spec) -> float:
    """The d_min of the spec's velocity damper [m]."""
    dampers = [t for _, t in spec.tasks() if isinstance(t, S.VelocityDamper)]
    if not dampers:
        raise SystemExit("the spec has no velocity_damper")
    return min(t.d_min for t in dampers)


def run(spec_path: str, scenario_name: str, label: str, noise: float, dropout: float, lag_ticks: int) -> dict:
    scenario_path = str(bundled_specs_dir() / "scenarios" / scenario_name)
    spec, scenario, robot, compiled = prepare(spec_path, scenario_path, (), False)
    groups = list(compiled.cells)
    models = tuple(SC.SkinModel(sensor=g, noise=noise, dropout=dropout, lag=lag_ticks * compiled.dt) for g in groups)
    if noise or dropout or lag_ticks:
        scenario = dataclasses.replace(scenario, skin_models=models)
    res = Simulation(compiled, robot, scenario, RunOptions(clearance=True)).run()
    s, log = res.summary, res.log
    d_min = damper_d_min(spec)
    true_min = np.asarray(log["true_min"])
    return {"scenario": scenario_name.removesuffix(".yaml"), "readings": label, "d_min_mm": d_min * 1000,
            "closest_true_mm": round(float(np.nanmin(true_min)) * 1000, 1),
            "ticks_inside_d_min_5mm": int(np.sum(true_min < d_min - INSIDE)),
            "min_clearance_mm": round(s["min_clearance_m"] * 1000, 1) if s.get("min_clearance_m") is not None else None,
            "contacts": s.get("contacts"), "ticks": s["ticks"], "relaxed": s.get("relaxed_ticks"),
            "fallback": s.get("fallback_ticks"), "dropouts": s.get("skin_dropouts", 0),
            "final_joint_error_rad": s.get("final_joint_error_rad")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(bundled_specs_dir() / "ur5_skin.stack"))
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    rows = []
    print("| scenario | readings | closest true distance | ticks > 5 mm inside d_min | min clearance | contacts "
          "| statuses | returns dropped | final joint error |")
    print("|---|---|---|---|---|---|---|---|---|")
    for scenario_name in args.scenarios:
        for label, noise, dropout, lag in EFFECTS:
            r = run(args.spec, scenario_name, label, noise, dropout, lag)
            rows.append(r)
            ok = r["ticks"] - r["relaxed"] - r["fallback"]
            statuses = f"{ok} ok, {r['relaxed']} relaxed, {r['fallback']} fallback"
            print(f"| {r['scenario']} | {label} | {r['closest_true_mm']} mm | {r['ticks_inside_d_min_5mm']} "
                  f"| {r['min_clearance_mm']} mm | {r['contacts']} | {statuses} | {r['dropouts']} "
                  f"| {r['final_joint_error_rad']:.4f} rad |", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"spec": args.spec, "inside_mm": INSIDE * 1000, "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
