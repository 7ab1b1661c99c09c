"""The UR5 skin stack on readings that behave like a real skin's: seeded noise, dropouts (read as
nothing seen) and lag on the skin's readings, on ur5-test1, ur5-test2 and the detour, in one of two
loops:

* ``--loop mujoco`` (default): ``lexstack``'s own simulation, the effects on the simulated
  rangefinders (a scenario's ``skin_models``);
* ``--loop kinematic``: a loop of this script's own, through the public API only — the controller
  from ``lexstack.load``, the scene from ``lexstack.mujoco.scene``, the readings from
  ``lexstack.mujoco.attach`` on a model posed (not simulated) at each tick's configuration, the
  commanded joint velocities integrated exactly (q ← q + dt·q̇), the same seeded effects
  (``lexstack.runtime.sensing.CellEffects``) on the readings the controller is given. With
  ``--mean-of N`` the loop hands the controller each cell's mean over its last N readings
  that were returns (nothing seen when fewer than half of them were): a filter of the loop's
  own, to measure what averaging buys against noise and costs in lag.

Per run: the closest true distance (the readings before the effects), the ticks on which it was
more than 5 mm inside the damper's d_min, the statuses, the returns dropped and the final joint
error.

    python benchmarks/skin_realism.py [--loop mujoco|kinematic] [--spec ur5_skin.stack] [--duration S] [--json out.json]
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


def run(spec_path: str, scenario_name: str, label: str, noise: float, dropout: float, lag_ticks: int,
        duration: float | None = None) -> dict:
    """One row in lexstack's MuJoCo simulation; ``duration`` [s]: the run's length in place of the
    scenario's (None: the scenario's)."""
    scenario_path = str(bundled_specs_dir() / "scenarios" / scenario_name)
    spec, scenario, robot, compiled = prepare(spec_path, scenario_path, (), False)
    if duration is not None:
        scenario = dataclasses.replace(scenario, duration=duration)
    groups = list(compiled.cells)
    models = tuple(SC.SkinModel(sensor=g, noise=noise, dropout=dropout, lag=lag_ticks * compiled.dt) for g in groups)
    if noise or dropout or lag_ticks:
        scenario = dataclasses.replace(scenario, skin_models=models)
    res = Simulation(compiled, robot, scenario, RunOptions(clearance=True)).run()
    s, log = res.summary, res.log
    d_min = damper_d_min(spec)
    true_min = np.asarray(log["true_min"])
    return {"scenario": scenario_name.removesuffix(".yaml"), "readings": label, "duration_s": scenario.duration,
            "d_min_mm": d_min * 1000,
            "closest_true_mm": round(float(np.nanmin(true_min)) * 1000, 1),
            "ticks_inside_d_min_5mm": int(np.sum(true_min < d_min - INSIDE)),
            "min_clearance_mm": round(s["min_clearance_m"] * 1000, 1) if s.get("min_clearance_m") is not None else None,
            "contacts": s.get("contacts"), "ticks": s["ticks"], "relaxed": s.get("relaxed_ticks"),
            "fallback": s.get("fallback_ticks"), "dropouts": s.get("skin_dropouts", 0),
            "final_joint_error_rad": s.get("final_joint_error_rad")}


def mean_of_returns(window: list[np.ndarray]) -> np.ndarray:
    """Per cell, the mean of the returns (finite readings [m]) in ``window`` (the last readings, each
    (cells,)), and inf (nothing seen) where fewer than half of them are returns."""
    stack = np.asarray(window)
    returns = np.isfinite(stack)
    count = returns.sum(axis=0)
    mean = np.where(returns, stack, 0.0).sum(axis=0) / np.maximum(count, 1)
    return np.where(2 * count >= len(window), mean, np.inf)


def run_kinematic(spec_path: str, scenario_name: str, label: str, noise: float, dropout: float,
                  lag_ticks: int, mean_of: int = 1, duration: float | None = None) -> dict:
    """One row in this script's own kinematic loop (module docstring); ``mean_of``: the readings
    the controller is given are each cell's :func:`mean_of_returns` over its last that many;
    ``duration`` [s] as in :func:`run`."""
    import mujoco

    import lexstack
    import lexstack.mujoco
    from lexstack.runtime.controller import RobotState, StepStatus
    from lexstack.runtime.sensing import NO_HIT, CellEffects

    scenario_path = str(bundled_specs_dir() / "scenarios" / scenario_name)
    controller = lexstack.load(spec_path, scenario_path)
    scenario, robot, dt = controller.scenario, controller.robot, controller.dt
    model = lexstack.mujoco.scene(controller).compile()
    data = mujoco.MjData(model)
    skin = lexstack.mujoco.attach(model, controller, actuators=False)
    cells = controller.compiled.cells
    effects = {g: CellEffects(SC.SkinModel(sensor=g, noise=noise, dropout=dropout, lag=lag_ticks * dt), len(cs),
                              cs[0].range, dt, scenario.seed) for g, cs in cells.items()}
    q = Simulation.initial_configuration_of(robot, scenario)
    v = np.zeros(robot.nv)
    controller.reset(RobotState(q, v))
    d_min = damper_d_min(lexstack.load_spec(spec_path))
    ticks = int(round((scenario.duration if duration is None else duration) / dt))
    closest, inside, statuses = np.inf, 0, {"ok": 0, "relaxed": 0, "fallback": 0}
    windows: dict[str, list[np.ndarray]] = {g: [] for g in cells}
    for k in range(ticks):
        skin.set_state(data, q)                   # the arm is where its commands put it
        true = skin.readings(data)
        measured = {}
        for g, d in true.items():
            raw = effects[g].apply(np.where(np.isfinite(d), d, NO_HIT), k)
            measured[g] = np.where(raw >= 0, raw, np.inf)
            if mean_of > 1:
                windows[g] = (windows[g] + [measured[g]])[-mean_of:]
                measured[g] = mean_of_returns(windows[g])
        nearest = min(float(d.min()) for d in true.values())
        closest = min(closest, nearest)
        inside += nearest < d_min - INSIDE
        step = controller.step(RobotState(q, v), measured, time_s=k * dt)
        statuses["ok" if step.status is StepStatus.OK else
                 "relaxed" if step.status is StepStatus.RELAXED else "fallback"] += 1
        v = np.asarray(step.command, dtype=float)
        q = q + dt * v
    goal = robot.joint_positions(robot.configuration(np.asarray(scenario.trajectory.waypoints[-1].q, dtype=float)))
    return {"scenario": scenario_name.removesuffix(".yaml"), "readings": label, "loop": "kinematic",
            "duration_s": ticks * dt,
            "mean_of": mean_of,
            "d_min_mm": d_min * 1000, "closest_true_mm": round(closest * 1000, 1),
            "ticks_inside_d_min_5mm": int(inside),
            "min_clearance_mm": None, "contacts": None, "ticks": ticks, "relaxed": statuses["relaxed"],
            "fallback": statuses["fallback"], "dropouts": sum(e.dropouts for e in effects.values()),
            "held_returns": controller.counters.get("held_returns", 0),
            "final_joint_error_rad": float(np.abs(robot.joint_positions(q) - goal).max())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default=str(bundled_specs_dir() / "ur5_skin.stack"))
    ap.add_argument("--scenarios", nargs="*", default=list(SCENARIOS))
    ap.add_argument("--loop", choices=("mujoco", "kinematic"), default="mujoco",
                    help="lexstack's MuJoCo simulation, or this script's own kinematic loop")
    ap.add_argument("--mean-of", type=int, default=1, metavar="N",
                    help="kinematic loop: give the controller each cell's mean over its last N returns")
    ap.add_argument("--duration", type=float, metavar="S",
                    help="run every scenario for S seconds instead of its own duration (tells an arm that is "
                         "slowed from one that is stuck)")
    ap.add_argument("--json", help="write the rows here")
    args = ap.parse_args(argv)
    if args.mean_of < 1 or (args.mean_of > 1 and args.loop != "kinematic"):
        ap.error("--mean-of N: N >= 1, with --loop kinematic")
    if args.duration is not None and not args.duration > 0:
        ap.error("--duration S: S > 0")
    rows = []
    print("| scenario | readings | closest true distance | ticks > 5 mm inside d_min | min clearance | contacts "
          "| statuses | returns dropped | final joint error |")
    print("|---|---|---|---|---|---|---|---|---|")
    for scenario_name in args.scenarios:
        for label, noise, dropout, lag in EFFECTS:
            if args.loop == "kinematic":
                r = run_kinematic(args.spec, scenario_name, label, noise, dropout, lag, args.mean_of, args.duration)
            else:
                r = run(args.spec, scenario_name, label, noise, dropout, lag, args.duration)
            rows.append(r)
            ok = r["ticks"] - r["relaxed"] - r["fallback"]
            statuses = f"{ok} ok, {r['relaxed']} relaxed, {r['fallback']} fallback"
            print(f"| {r['scenario']} | {label} | {r['closest_true_mm']} mm | {r['ticks_inside_d_min_5mm']} "
                  f"| {r['min_clearance_mm']} mm | {r['contacts']} | {statuses} | {r['dropouts']} "
                  f"| {r['final_joint_error_rad']:.4f} rad |", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"spec": args.spec, "loop": args.loop, "mean_of": args.mean_of, "duration_s": args.duration,
                       "inside_mm": INSIDE * 1000,
                       "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
