"""Does every contact wrench the controller commands stay inside the true Coulomb cone?

``friction_cone`` linearises each corner's cone ‖f_t‖ ≤ μ f_n as a pyramid: inscribed (the
default) or circumscribed (``fit circumscribed``). A sole held as one wrench (6 variables) gets
the faces of the cone of wrenches its corners' pyramids make, so a commanded wrench says nothing
directly about corner forces. This script asks the question the hardware asks: is there a set of
corner forces, each inside the *true* (circular) cone, that makes the commanded wrench? And, per
tick and sole, what is the smallest friction coefficient μ* for which there is one?

μ* comes from bisection on a second-order-cone feasibility problem solved by Clarabel (an oracle
that shares no code with the pyramid rows): corner forces f_i (contact frame) with Σ f_i = F,
Σ c_i × f_i = M_o and ‖(f_i,x, f_i,y)‖ ≤ μ f_i,z. The run is the simulation of a scenario with the
spec as written and with its pyramids switched to the other fit; soles carrying less than
``--min-load`` newtons are skipped (a sole leaving the floor has no meaningful ratio).

Run: ``python benchmarks/friction_check.py [--spec S] [--scenario SC] [--json OUT]``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np
import pinocchio as pin
import scipy.sparse as sp

from _common import machine_info

#: relative enlargement of the sole in the oracle (10 µm per m)
CORNER_TOL = 1e-5


def with_fit(spec, fit: str):
    """``spec`` with every friction_cone task's pyramid fitted as ``fit``."""
    return dataclasses.replace(spec, levels=tuple(dataclasses.replace(lv, tasks=tuple(
        dataclasses.replace(t, fit=fit) if t.KIND == "friction_cone" else t for t in lv.tasks))
        for lv in spec.levels))


def simulate(spec, scenario_name: str):
    """Per tick: {contact: (F, M_o) in the contact frame}, and the compiled stack."""
    from lexstack.runtime.controller import Controller, RobotState
    from lexstack.runtime.loading import prepare
    from lexstack.runtime.loop import Simulation
    from lexstack.runtime.world import build_world
    spec, scenario, robot, compiled = prepare(spec, scenario_name)
    world = build_world(robot, compiled, scenario)
    q0 = Simulation.initial_configuration_of(robot, scenario)
    world.set_state(q0)
    model, data = robot.model, robot.model.createData()
    frames = {name: model.getFrameId(c.frame) for name, c in compiled.contacts.items()}
    out = []
    with Controller(compiled, robot, scenario=scenario) as ctl:
        ctl.reset(RobotState(q0, np.zeros(robot.nv)))
        for k in range(int(round(scenario.duration / compiled.dt))):
            q, v = world.state()
            step = ctl.step(RobotState(q, v), time_s=k * compiled.dt)
            if step.x is not None:
                pin.framesForwardKinematics(model, data, q)
                tick = {}
                for name, c in compiled.contacts.items():
                    R = data.oMf[frames[name]].rotation
                    x = step.x[c.force_start: c.force_start + c.size]
                    if c.wrench:
                        F, M = x[:3], x[3:]
                    else:
                        f = x.reshape(-1, 3)
                        corners = np.asarray(c.corners) @ R.T
                        F, M = f.sum(0), np.cross(corners, f).sum(0)
                    tick[name] = (R.T @ F, R.T @ M)
                out.append(tick)
            world.apply(step.command)
            world.step(k * compiled.dt, ())
    return out, compiled


def holdable(F, M, corners, mu) -> bool:
    """Whether corner forces inside the circular cones of friction ``mu`` make (F, M_o)."""
    import clarabel
    k = len(corners)
    n = 3 * k
    A_eq = np.zeros((6, n))
    for i, c in enumerate(corners):
        A_eq[:3, 3 * i: 3 * i + 3] = np.eye(3)
        cx = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
        A_eq[3:, 3 * i: 3 * i + 3] = cx
    rows = [A_eq]
    for i in range(k):
        # s = −A x ∈ SOC: (μ f_z, f_x, f_y)
        block = np.zeros((3, n))
        block[0, 3 * i + 2] = -mu
        block[1, 3 * i] = -1.0
        block[2, 3 * i + 1] = -1.0
        rows.append(block)
    A = sp.csc_matrix(np.vstack(rows))
    b = np.concatenate([F, M, np.zeros(3 * k)])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    cones = [clarabel.ZeroConeT(6)] + [clarabel.SecondOrderConeT(3)] * k
    solver = clarabel.DefaultSolver(sp.csc_matrix((n, n)), np.zeros(n), A, b, cones, settings)
    status = str(solver.solve().status)
    return status in ("Solved", "AlmostSolved")


def needed_mu(F, M, corners, hi: float, steps: int = 14) -> float:
    """The smallest μ in [0, hi] for which the wrench is holdable (hi · 2 when not even at hi: its
    centre of pressure is outside the sole)."""
    if not holdable(F, M, corners, hi):
        return 2 * hi
    lo = 0.0
    for _ in range(steps):
        mid = (lo + hi) / 2
        if holdable(F, M, corners, mid):
            hi = mid
        else:
            lo = mid
    return hi


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="talos_robust.stack.yaml")
    ap.add_argument("--scenario", default="balance-test2.yaml")
    ap.add_argument("--every", type=int, default=2, help="check every N-th tick")
    ap.add_argument("--min-load", type=float, default=50.0, metavar="N")
    ap.add_argument("--json", metavar="OUT")
    args = ap.parse_args(argv)
    from lexstack.runtime.loading import load_any_spec
    t0 = time.perf_counter()
    spec = load_any_spec(args.spec)
    report = {"spec": args.spec, "scenario": args.scenario, "min_load_N": args.min_load, "fits": {}}
    for fit in ("inscribed", "circumscribed"):
        ticks, compiled = simulate(with_fit(spec, fit), args.scenario)
        ratios = []
        for tick in ticks[::args.every]:
            for name, (F, M) in tick.items():
                if F[2] < args.min_load:
                    continue
                c = compiled.contacts[name]
                # a sole 1 µm wider per 10 cm: a centre of pressure the QP put on a corner, to its
                # tolerance, is not read as infeasible (there is no friction that holds a wrench
                # whose centre of pressure lies a hair outside the sole)
                corners = np.asarray(c.corners) * (1 + CORNER_TOL)
                ratios.append(needed_mu(F, M, corners, 2 * c.mu) / c.mu)
        r = np.array(ratios)
        report["fits"][fit] = {"checked": int(r.size), "worst_mu_needed_over_mu": round(float(r.max()), 4),
                               "median_mu_needed_over_mu": round(float(np.median(r)), 4),
                               "share_above_mu": round(float((r > 1 + 1e-3).mean()), 4)}
    report["wall_s"] = round(time.perf_counter() - t0, 1)
    report["machine"] = machine_info()
    print(json.dumps({k: v for k, v in report.items() if k != "machine"}, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
