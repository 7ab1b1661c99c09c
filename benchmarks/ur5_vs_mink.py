"""Control tick of lexstack's UR5 skin stack vs mink on the equivalent problem, in one process.

Both controllers see the same MuJoCo UR5, the same box (scenario ur5-test1) and the
same sequence of robot states (replayed from a lexstack run of ur5-test1, so the
box is within sensor range for a good part of it):

* lexstack: strict 3-level hierarchy — joint limits > velocity damper on the 8-cell
  skin ring (distances from the rangefinders) > posture; cascade over DAQP.
* mink: one weighted QP — posture task, ConfigurationLimit, CollisionAvoidanceLimit
  between the robot's collision geoms and the box (geometric distances); DAQP via
  qpsolvers.

Timed per tick: lexstack = ``Controller.step`` (input checks, parameters, rows, the
hierarchy, the command); mink = Configuration.update + solve_ik. Simulation and sensing
(mj_forward) are excluded on both sides. Prints medians, percentiles and
``ratio`` = lexstack / mink (medians).

    pip install mink
    python benchmarks/ur5_vs_mink.py [--json] [--codegen] [--repeats 3]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from lexstack.runtime.noise import ESTIMATOR

from _common import machine_info, noisy_states, stats, version  # noqa: E402 - this folder's shared helpers

ROOT = Path(__file__).resolve().parents[1]


class MinkPeer:
    """mink on the lexstack world's MuJoCo UR5: a posture task with the configuration limits and a
    collision-avoidance limit between the robot's geoms and the obstacles, the damper's d_min and the
    skin's range, solved with DAQP (module docstring). ``step(q, q_ref, dt)``: one tick's joint
    velocities [rad/s], None when the solver fails; the world must be at ``q`` (mj_forward)."""

    def __init__(self, world, spec, compiled):
        import mink
        model = world.model
        self._mink = mink
        self.configuration = mink.Configuration(model)
        self.posture = mink.PostureTask(model, cost=1.0)
        box = list(world.obstacle_geoms)
        d_min = next(t.d_min for _, t in spec.tasks() if t.KIND == "velocity_damper")
        rng = next(iter(compiled.cells.values()))[0].range
        self.limits = [mink.ConfigurationLimit(model, gain=0.2 * compiled.dt),
                       mink.CollisionAvoidanceLimit(model, geom_pairs=[(list(world.robot_geoms), box)], gain=0.1,
                                                    minimum_distance_from_collisions=d_min,
                                                    collision_detection_distance=rng)]

    def step(self, q: np.ndarray, q_ref: np.ndarray, dt: float) -> np.ndarray | None:
        self.configuration.update(q)
        self.posture.set_target(q_ref)
        return self._mink.solve_ik(self.configuration, [self.posture], dt, solver="daqp", damping=1e-6,
                                   limits=self.limits)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", action="store_true")
    p.add_argument("--codegen", action="store_true", help="use lexstack's generated C for the rows")
    p.add_argument("--repeats", type=int, default=3, help="passes over the replayed states")
    p.add_argument("--spec", default=str(ROOT / "specs" / "ur5_skin.stack"))
    p.add_argument("--scenario", default=str(ROOT / "specs" / "scenarios" / "ur5-test1.yaml"))
    p.add_argument("--states", choices=("noisy", "recorded"), default="noisy",
                   help="both peers read the joint positions through a state estimator's noise (default: 1 mrad, "
                        "seeded; the skin reads the recorded state) or as recorded")
    args = p.parse_args(argv)
    from lexstack.runtime.threads import limit_blas_threads
    limit_blas_threads(1)       # as the CLI does: a tick's matrices are small (docs/api.md, Threads)

    try:
        import mink  # noqa: F401 - only whether it is there
    except ImportError:
        print("mink is not installed: pip install mink", file=sys.stderr)
        return 2

    from lexstack.runtime.controller import Controller, RobotState
    from lexstack.runtime.loading import prepare
    from lexstack.runtime.loop import RunOptions, Simulation
    from lexstack.runtime.sensing import SkinSensing

    spec, scenario, robot, compiled = prepare(args.spec, args.scenario, (), args.codegen)
    # the states to replay: a lexstack run of the scenario
    sim = Simulation(compiled, robot, scenario, RunOptions(clearance=False))
    replay = sim.run()
    qs = replay.log["q"]
    world = sim.world
    controller = Controller(compiled, robot, scenario=scenario)
    sensing = SkinSensing(world, {g: len(c) for g, c in compiled.cells.items()}, scenario)

    peer = MinkPeer(world, spec, compiled)      # mink on the same MuJoCo model

    ours, theirs, active = [], [], 0
    cpu = {"lexstack": [], "mink": []}
    v = np.zeros(robot.nv)
    read = [q for q, _, _ in noisy_states(robot, [(q, v, 0.0) for q in qs])] if args.states == "noisy" else list(qs)
    for rep in range(args.repeats):
        controller.reset(RobotState(read[0], v))
        for k, q in enumerate(qs):
            t = k * compiled.dt
            world.set_state(q)                       # the skin reads the recorded state
            distances, _ = sensing.read(t, k)
            world.set_state(read[k])                 # mj_forward: kinematics for mink, at the state both read
            q_ref = controller.references.joint_refs(t)["trajectory"][0]
            c0, t0 = time.thread_time(), time.perf_counter()
            step = controller.step(RobotState(read[k], v), distances, time_s=t)
            t1, c1 = time.perf_counter(), time.thread_time()
            vel = peer.step(read[k], q_ref, compiled.dt)
            t2, c2 = time.perf_counter(), time.thread_time()
            if not step.ok or vel is None:
                raise RuntimeError("a solver failed during the benchmark")
            if rep == 0 and np.isfinite(step.levels[1].ub).any():
                active += 1
            if k >= 5 or rep > 0:             # skip warm-up
                ours.append(t1 - t0)
                theirs.append(t2 - t1)
                cpu["lexstack"].append(c1 - c0)
                cpu["mink"].append(c2 - c1)
    o, m = stats(ours), stats(theirs)
    report = {
        "problem": "UR5, posture + joint limits + collision avoidance against the ur5-test1 box, DAQP",
        "machine": machine_info(),
        "states": int(len(qs)), "ticks_with_active_damper_rows": int(active), "repeats": args.repeats,
        "state_noise": (ESTIMATOR.describe() + " (joints only: a fixed base)") if args.states == "noisy"
                       else "none",
        "lexstack": {**o, "cpu": stats(cpu["lexstack"]), "hierarchy": "strict, 3 levels",
                     "cells": int(sum(len(c) for c in compiled.cells.values())),
                     "codegen": bool(compiled.codegen_library)},
        "mink": {**m, "cpu": stats(cpu["mink"]), "hierarchy": "weighted, 1 QP", "version": version("mink")},
        "ratio": round(o["median_us"] / m["median_us"], 3),
        "ratio_mink_over_lexstack_median": round(m["median_us"] / o["median_us"], 3),
    }
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"lexstack (strict 3 levels, {report['lexstack']['cells']} cells): median {o['median_us']} us, "
              f"p99 {o['p99_us']} us, max {o['max_us']} us, CPU p99 {report['lexstack']['cpu']['p99_us']} us")
        print(f"mink (weighted QP, box distance limit):       median {m['median_us']} us, p99 {m['p99_us']} us")
        print(f"ratio lexstack / mink (median): {report['ratio']}")
    return 0




if __name__ == "__main__":
    sys.exit(main())
