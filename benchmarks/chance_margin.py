"""How much room a chance-constrained capture-point row keeps, against the quantile it stands for.

A ``chance`` row at risk r promises: with the links' inertial parameters random in their
polytopes (the law of the row's ``law``), the predicted capture point passes the row with
probability ≤ r. Its *margin* is how far the row's bound on B_i ξ lies beyond the capture point of
the controller's own model; the promise needs no more than the (1 − r) quantile of B_i (ξ(φ) − ξ̂)
over the law. This script measures both on the states of a real run:

1. Simulate scenario ``balance-test2`` (right-hand reach, 3 s) with the spec (default: the bundled
   ``talos_chance.stack.yaml``) in MuJoCo, recording every tick's state, the commanded v̇ and the
   v̇ of the tick before (the rows' reference for ``terms all``).
2. At every ``--every``-th tick, evaluate the compiled rows at that state and read each finite
   edge's bound on B_i ξ at the commanded v̇ (the larger of its two ω ends).
3. Sample ``--samples`` models around the controller's (each uncertain link: mass × (1 + x), CoM +
   δ, independent per link; ``uniform``: x and δ uniform in the polytope; ``vertex``: every link
   at a random vertex of its box, the extreme zero-mean law inside the polytope) and compute each
   sample's predicted capture point at the commanded v̇ with pinocchio (not the compiler's code):
   ξ = c + (Δt + s) ċ + s Δt c̈, s = sqrt((c_z − z)/g).
4. Per edge: margin = bound − B_i ξ̂, q = the empirical (1 − risk) quantile of B_i (ξ − ξ̂), the
   ratio margin / q, and the share of samples past the bound.

Run: ``python benchmarks/chance_margin.py [--spec S] [--law uniform|vertex] [--json OUT]``.
"""
from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
import time

import numpy as np
import pinocchio as pin

from _common import machine_info

GRAVITY = 9.81


def simulate(spec, scenario_name: str):
    """(compiled, robot, initial q, per-tick records) of one simulated run of ``spec`` (a path, a
    bundled name or a Spec)."""
    from lexstack.runtime.controller import Controller, RobotState
    from lexstack.runtime.loading import prepare
    from lexstack.runtime.loop import Simulation
    from lexstack.runtime.world import build_world
    spec, scenario, robot, compiled = prepare(spec, scenario_name)
    world = build_world(robot, compiled, scenario)
    q0 = Simulation.initial_configuration_of(robot, scenario)
    world.set_state(q0)
    ticks = int(round(scenario.duration / compiled.dt))
    records = []
    with Controller(compiled, robot, scenario=scenario) as ctl:
        ctl.reset(RobotState(q0, np.zeros(robot.nv)))
        previous = None
        for k in range(ticks):
            q, v = world.state()
            step = ctl.step(RobotState(q, v), time_s=k * compiled.dt)
            if step.x is not None:
                records.append({"k": k, "q": q.copy(), "v": v.copy(), "x": step.x.copy(),
                                "previous": None if previous is None else previous.copy(),
                                "jrefs": ctl.references.joint_refs(k * compiled.dt),
                                "targets": dict(ctl.references.targets), "status": step.status.value})
                previous = step.x
            world.apply(step.command)
            world.step(k * compiled.dt, ())
        return compiled, robot, q0, records


def edge_bounds(compiled, robot, q0, rec):
    """(B (E×2) of the finite edges, z, the rows' bound on B_i ξ at the commanded v̇ per edge)."""
    from lexstack.compiler.inputs import TickInputs
    ti = TickInputs(compiled, robot)
    ti.reset(q0)
    ti.previous = rec["previous"]
    values = ti.values(rec["q"], rec["v"], {}, rec["jrefs"], rec["targets"])
    rows = compiled.evaluate(values)
    li, task = next((li, t) for li, lv in enumerate(compiled.levels) for t in lv.tasks if t.kind == "capture_point")
    names = compiled.levels[li].row_names[task.start:task.stop]
    A, ub = rows[li].A[task.start:task.stop], rows[li].ub[task.start:task.stop]
    B, b = values[f"{task.label}_B"], values[f"{task.label}_b"]
    z = float(np.ravel(values[f"{task.label}_z"])[0])
    E = B.shape[0]
    edge = [i for i, n in enumerate(names) if "[edge" in n]
    ends = np.array(edge).reshape(-1, E) if len(edge) > E else np.array(edge).reshape(1, E)
    with np.errstate(invalid="ignore"):
        per_end = [A[idx] @ rec["x"] + b - ub[idx] for idx in ends]     # B_i ξ the row allows, per ω end
    finite = np.isfinite(b)
    return B[finite], z, np.max(per_end, axis=0)[finite], task


def sampled_xi(model, q, v, dv, z, dt, uncertain, mass, com, n, law, rng):
    """(n, 3) predicted capture points of models sampled around ``model`` (pinocchio)."""
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, dv)
    N = np.zeros((3, n, 3))
    D = np.zeros(n)
    corners = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        lever = np.asarray(inertia.lever)
        if j in uncertain and n > 1:
            if law == "uniform":
                x = rng.uniform(-mass, mass, n)
                delta = rng.uniform(-com, com, (n, 3))
            else:
                x = mass * rng.choice([-1.0, 1.0], n)
                delta = com * corners[rng.integers(0, 8, n)]
            m, levers = inertia.mass * (1 + x), lever + delta
        else:
            m, levers = np.full(n, inertia.mass), np.tile(lever, (n, 1))
        M, vel, acc = data.oMi[j], data.v[j], data.a[j]
        w, al, R = vel.angular, acc.angular, M.rotation
        vp = vel.linear + np.cross(w, levers)
        ap = acc.linear + np.cross(al, levers) + np.cross(w, vp)
        for k, f in enumerate((M.translation + levers @ R.T, vp @ R.T, ap @ R.T)):
            N[k] += m[:, None] * f
        D += m
    c, cd, cdd = (N[k] / D[:, None] for k in range(3))
    s = np.sqrt(np.maximum(c[:, 2:3] - z, 1e-3) / GRAVITY)
    return c + (dt + s) * cd + s * dt * cdd


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="talos_chance.stack.yaml")
    ap.add_argument("--scenario", default="balance-test2.yaml")
    ap.add_argument("--every", type=int, default=10, help="measure every N-th tick")
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--sampling", choices=("uniform", "vertex"), default="uniform",
                    help="the law the oracle samples (default uniform)")
    ap.add_argument("--law", choices=("uniform", "any", "gaussian"), default=None,
                    help="set the chance rows' law (default: the spec's)")
    ap.add_argument("--accel-step", type=float, default=None, metavar="RAD_S2",
                    help="set the rows' accel_step [rad/s^2] (default: the spec's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args(argv)
    from lexstack.compiler.resolve import moving_links, uncertain_links
    from lexstack.runtime.loading import load_any_spec
    t0 = time.perf_counter()
    spec = load_any_spec(args.spec)
    changes = {k: v for k, v in (("law", args.law), ("accel_step", args.accel_step)) if v is not None}
    if changes:
        spec = dataclasses.replace(spec, levels=tuple(dataclasses.replace(lv, tasks=tuple(
            dataclasses.replace(t, **changes) if t.KIND == "capture_point" else t for t in lv.tasks))
            for lv in spec.levels))
    compiled, robot, q0, records = simulate(spec, args.scenario)
    cp = next(t for _, t in spec.tasks() if t.KIND == "capture_point")
    names = cp.chance or cp.robust
    polys = {p.name: p for p in spec.uncertainties}
    if len({(polys[n].mass, polys[n].com) for n in names}) != 1 or any(polys[n].vertices for n in names):
        print("this script samples one box polytope for every uncertain link", file=sys.stderr)
        return 2
    mass, com = polys[names[0]].mass, polys[names[0]].com
    links = moving_links(robot)
    covered = uncertain_links(spec, robot)
    uncertain = {links[link] for n in names for link in covered[n]}
    risk = cp.risk if cp.chance else 0.0
    quantile = 1.0 - (risk if risk else 0.01)
    rng = np.random.default_rng(args.seed)
    per_edge = []
    for rec in records[::args.every]:
        B, z, bound, task = edge_bounds(compiled, robot, q0, rec)
        dv = rec["x"][:robot.nv]
        nominal = sampled_xi(robot.model, rec["q"], rec["v"], dv, z, compiled.dt, uncertain, 0, 0, 1, "uniform",
                             rng)[0]
        xi = sampled_xi(robot.model, rec["q"], rec["v"], dv, z, compiled.dt, uncertain, mass, com, args.samples,
                        args.sampling, rng)
        dev = (xi[:, :2] - nominal[:2]) @ B.T                             # (n, E)
        margin = bound - B @ nominal[:2]
        q = np.quantile(dev, quantile, axis=0)
        past = (dev > margin).mean(axis=0)
        for i in range(B.shape[0]):
            per_edge.append({"tick": rec["k"], "edge": i, "margin_mm": 1000 * margin[i], "quantile_mm": 1000 * q[i],
                             "ratio": margin[i] / q[i] if q[i] > 0 else float("inf"), "past_bound": past[i]})
    ratios = np.array([e["ratio"] for e in per_edge])
    margins = np.array([e["margin_mm"] for e in per_edge])
    quants = np.array([e["quantile_mm"] for e in per_edge])
    past = np.array([e["past_bound"] for e in per_edge])
    report = {
        "spec": args.spec, "scenario": args.scenario, "law": cp.law or "uniform", "sampling": args.sampling,
        "accel_step": cp.accel_step, "risk": risk, "mass": mass, "com_m": com,
        "states": len(records[::args.every]), "edges": len(per_edge), "samples_per_state": args.samples,
        "margin_mm": {"min": float(margins.min()), "median": float(np.median(margins)), "max": float(margins.max())},
        "quantile_mm": {"min": float(quants.min()), "median": float(np.median(quants)), "max": float(quants.max())},
        "ratio": {"median": float(np.median(ratios)), "p90": float(np.percentile(ratios, 90)),
                  "max": float(ratios.max()), "min": float(ratios.min())},
        "past_bound": {"mean": float(past.mean()), "max_edge": float(past.max())},
        "statuses": {s: sum(r["status"] == s for r in records) for s in {r["status"] for r in records}},
        "wall_s": round(time.perf_counter() - t0, 1), "machine": machine_info(),
    }
    print(json.dumps({k: v for k, v in report.items() if k != "machine"}, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dict(report, per_edge=per_edge), f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
