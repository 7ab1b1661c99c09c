"""Control tick of lexstack's Talos balance stacks vs PlaCo's DynamicsSolver on the closest problem, in one process.

Both controllers see the same Talos (example-robot-data ``talos_reduced.urdf``, free-flyer base, the
SRDF's rotor inertias and gear ratios) and the same sequence of robot states, replayed from a lexstack
MuJoCo simulation of scenario balance-test2 (right-hand reach, reach kp 40 /s², 3 s at 2 ms = 1,500
ticks), one recording per spec:

* lexstack: ``talos_robust.stack.yaml`` or ``talos_balance.stack.yaml`` — a strict 4-level hierarchy,
  hard dynamics (equations of motion, rigid sole contacts with kp 30 / kd 10 drift correction) >
  constraints (torque, acceleration 30 rad/s², joint-position and 9.14 rad/s velocity limits,
  each sole's wrench inside the cone its 4 corners' friction pyramids make (inscribed in the μ 0.3
  cone since 2026-12-24: faces μ cos 45° = 0.21; PlaCo's |f_x|, |f_y| ≤ μ f_z is the circumscribed
  pyramid, so the two problems' friction differs by that factor): friction, centre
  of pressure and yaw-moment faces, 16 per sole) > balance (capture point inside the
  support polygon, 2 mm margin; robust: the bound holds for every link mass ±10 % and CoM ±10 mm) >
  tasks (reach kp 40 weight 1, posture kp 30 weight 1e-2, tangential force and moment
  regularisation weight 1e-5); cascade over DAQP.
* PlaCo (``placo.DynamicsSolver`` on a ``placo.RobotWrapper``): one weighted QP (eiquadprog) with
  decision variables q̈ (38) and one 6D wrench per sole (2 × 6):
  - hard: floating-base rows of the equations of motion (τ_base = 0) and a hard frame task per sole
    (``left_sole_link``/``right_sole_link`` at their poses at the first state, kp 30, kd 10) carrying a
    unilateral planar contact (``add_planar_contact``: length 0.2 m, width 0.13 m, μ 0.3: f_z ≥ 0,
    CoP inside the sole, |f_x|, |f_y| ≤ μ f_z);
  - hard inequalities: torque limits (URDF efforts), joint limits (PlaCo's safe-acceleration form,
    qdd_safe 30 rad/s²; the two gripper joints unbounded as lexstack leaves them out) and velocity
    limits (9.14 rad/s on every joint, one-period form as lexstack's);
  - soft: position task on ``gripper_right_base_link`` (kp 40, kd 2√kp, weight 1) to lexstack's
    target, joints task (kp 30, kd 2√kp, weight 1e-2) to the first state's joint positions, contact
    tangential-force and moment weights 1e-5, ``torque_cost`` 0 (lexstack has no torque cost);
    PlaCo's 1e-8 regularisation ≈ lexstack's damping 1e-8.

What PlaCo cannot express (``placo_cannot_express`` in the JSON): strict priority levels (it has
hard constraints and one weighted soft level, so the physical limits cannot rank above a relaxable
balance level above the tasks; its limits are hard, lexstack's relax with least violation);
capture-point (DCM) rows in the dynamics solver (``CoMPolygonConstraint`` with ``dcm`` exists only
for the kinematics solver), hence no robust capture-point bound over an inertial-parameter polytope
either; joint acceleration limits (no such constraint in the dynamics solver); lexstack's
"stop within one period" joint-limit rows (PlaCo uses a safe-deceleration bound); the yaw-moment
faces of the soles' wrench cones (PlaCo's planar contact has friction and centre-of-pressure rows, no
torsional friction bound). Both hold one 6D wrench per sole: 50 variables each.

Timed per state: lexstack = ``Controller.step`` (input checks, dynamics terms, parameters, rows, the
hierarchy, the command: everything but physics); PlaCo = ``update_kinematics`` + ``solve`` (M, h and
the Jacobians computed inside, the QP built and solved), after copying the state into
``robot.state`` (untimed). The two alternate in batches (ABBA order) over the same states; prints
medians, p10/p90 and ``ratio`` = lexstack / PlaCo (medians).

PlaCo 0.10.2 pins ``pin==3.8.0`` (and numpy < 2.4): install it with the bench extra in an environment
of its own if the rest of your tools need another pinocchio.

    pip install placo
    python benchmarks/talos_vs_placo.py [--json] [--codegen] [--repeats 3] [--batch 50]
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from lexstack.runtime.noise import ESTIMATOR

from _common import machine_info, noisy_states, record_states, stats, version  # noqa: E402 - this folder's shared helpers

ROOT = Path(__file__).resolve().parents[1]
#: PlaCo's "safe" joint deceleration [rad/s²]: lexstack's acceleration limit (PlaCo's default, 1, brakes far earlier)
QDD_SAFE = 30.0
SPECS = ("talos_robust.stack.yaml", "talos_balance.stack.yaml")

PLACO_CANNOT_EXPRESS = [
    "strict priority levels: PlaCo has hard constraints plus one weighted soft level, lexstack has 4 strict "
    "levels (dynamics > constraints > balance > tasks) solved lexicographically",
    "relaxable constraint level: lexstack's torque/acceleration/joint/velocity/friction rows are a soft level "
    "(least violation, reported as RELAXED); in PlaCo they are hard (infeasible -> solve fails)",
    "capture-point rows: no capture-point / DCM constraint in the DynamicsSolver (CoMPolygonConstraint with "
    "dcm=True exists for the KinematicsSolver only)",
    "robust capture-point bound over a polytope of link masses and CoMs (talos_robust): not expressible",
    "joint acceleration limits |qdd| <= 30 rad/s^2: no such constraint in the DynamicsSolver",
    "lexstack's torque-mode joint-limit rows (stop at the limit within one period); PlaCo uses "
    "qd + dt qdd <= sqrt(2 qdd_safe (q_max - q)) with qdd_safe set to 30 rad/s^2",
    "the yaw-moment faces of each sole's wrench cone (8 of its 16 faces: the torsional friction the corners' "
    "pyramids allow); PlaCo's planar contact has CoP-in-rectangle and |fx|,|fy| <= mu fz rows only",
    "joint selection for joint limits: done by widening the two gripper joints' limits in PlaCo's model",
]





def lexstack_sizes(compiled) -> dict:
    levels = []
    cp_rows = 0
    for lv in compiled.levels:
        cp = sum(t.stop - t.start for t in lv.tasks if t.kind == "capture_point")
        cp_rows += cp
        levels.append({"name": lv.name, "hard": lv.hard, "variables": compiled.n,
                       "slack_variables_if_relaxed": 0 if lv.hard else lv.n_ineq, "rows": lv.n_rows,
                       "equalities": lv.n_eq, "inequalities": lv.n_ineq, "capture_point_rows": cp,
                       "tasks": {t.label: t.stop - t.start for t in lv.tasks}})
    return {"variables": compiled.n, "variable_blocks": {v.name: v.size for v in compiled.variables},
            "levels": len(compiled.levels), "per_level": levels,
            "equality_rows": sum(lv.n_eq for lv in compiled.levels),
            "inequality_rows_two_sided": sum(lv.n_ineq for lv in compiled.levels),
            "capture_point_rows": cp_rows,
            "note": "inequality rows are two-sided (lb <= A x <= ub); when every level above the last can be met "
                    "the cascade is one QP: the last level's least squares under all rows above (see qp_solves)"}


class PlacoTalos:
    """PlaCo's DynamicsSolver set up as the closest problem to the lexstack Talos stacks."""

    GRIPPERS = ("gripper_left_joint", "gripper_right_joint")

    def __init__(self, robot, compiled, q0: np.ndarray, v0: np.ndarray, reach_target: np.ndarray,
                 reach_kp: float, posture_kp: float = 30.0, posture_weight: float = 1e-2):
        import placo
        from lexstack.compiler.robots import package_dirs

        self.placo = placo
        # the same URDF lexstack loads; package:// meshes resolve under example-robot-data's share folder
        self.robot = placo.RobotWrapper(package_dirs()[0], placo.Flags.ignore_collisions, robot.path.read_text())
        r = self.robot
        if list(r.joint_names()) != list(robot.joints):
            raise RuntimeError("PlaCo and lexstack disagree on Talos' joint order")
        # reflected rotor inertias (lexstack's model has them from the SRDF as pinocchio armature)
        for j, name in enumerate(robot.joints):
            iv = robot.joint_iv[j]
            r.set_rotor_inertia(name, float(robot.model.rotorInertia[iv]))
            r.set_gear_ratio(name, float(robot.model.rotorGearRatio[iv]))
            r.set_velocity_limit(name, 9.14)
        for name in self.GRIPPERS:            # lexstack's joint_limits leave the grippers out
            r.set_joint_limits(name, -1e3, 1e3)
        self.set_state(q0, v0)
        r.update_kinematics()

        s = self.solver = placo.DynamicsSolver(r)
        s.dt = compiled.dt
        s.enable_torque_limits(True)
        s.enable_joint_limits(True)
        s.enable_velocity_limits(True)
        for name in robot.joints:
            s.set_qdd_safe(name, QDD_SAFE)
        s.torque_cost = 0.0
        self.contacts = []
        for cname, info in compiled.contacts.items():
            frame = info.frame
            task = s.add_frame_task(frame, r.get_T_world_frame(frame))
            task.configure(cname, "hard", 1.0, 1.0)
            for sub in (task.position(), task.orientation()):
                sub.kp = 30.0
                sub.kd = 10.0
            corners = np.asarray(info.corners, dtype=float)
            contact = s.add_planar_contact(task)
            contact.length = float(np.ptp(corners[:, 0]))
            contact.width = float(np.ptp(corners[:, 1]))
            contact.mu = float(info.mu)
            # lexstack regularises the tangential force and the moments (weight 1e-5). PlaCo 0.10.2 has no
            # tangential-only weight: weight_tangentials acts on (f_y, f_z) (measured: it evens the normal
            # forces out) and weight_forces on (f_x, f_y, f_z); both would penalise the normal force, which
            # the CoM acceleration changes, so only the moments are regularised
            contact.weight_forces = 0.0
            contact.weight_tangentials = 0.0
            contact.weight_moments = 1e-5
            self.contacts.append(contact)
        self.reach = s.add_position_task("gripper_right_base_link", np.asarray(reach_target, dtype=float))
        self.reach.configure("reach", "soft", 1.0)
        self.reach.kp = reach_kp
        self.posture = s.add_joints_task()
        self.posture.set_joints({name: float(x) for name, x in zip(robot.joints, robot.joint_positions(q0))})
        self.posture.configure("posture", "soft", posture_weight)
        self.posture.kp = posture_kp

    def set_state(self, q: np.ndarray, v: np.ndarray) -> None:
        self.robot.state.q = q
        self.robot.state.qd = v

    def tick(self):
        self.robot.update_kinematics()
        return self.solver.solve(False)

    def sizes(self) -> dict:
        p = self.solver.problem
        n_act = self.robot.model.nv - 6
        return {"qp_variables_before_elimination": int(p.n_variables),
                "hard_equalities_eliminated": int(p.determined_variables),
                "qp_free_variables": int(p.free_variables), "slack_variables": int(p.slack_variables),
                "fixed_variables": int(p.fixed_variables),
                "qp_inequalities_one_sided": int(p.n_inequalities),
                "qp_equalities_after_elimination": int(p.n_equalities),
                "breakdown": {"variables": f"qdd[{self.robot.model.nv}] + 2 sole wrenches [6]",
                              "hard_equalities": "floating-base torque = 0 [6] + 2 hard sole frame tasks [6 each]",
                              "inequalities_one_sided": f"2 planar contacts x 9 + torque 2x{n_act} + joint and "
                                                        f"velocity limits merged into one pair of qdd bounds 2x{n_act}"
                                                        " (measured: each alone adds 64, both 64)",
                              "soft_terms": "reach [3], posture [32], contact moments [3] per sole, torque cost "
                                            "(weight 0)"},
                "levels": "1 (hard constraints + one weighted objective)", "qp_solver": "eiquadprog (dense)"}


def bench_spec(spec_name: str, scenario_path: str, args) -> dict:
    from lexstack.runtime.controller import Controller, RobotState, StepStatus

    spec_path = spec_name if Path(spec_name).is_file() else str(ROOT / "specs" / spec_name)
    scenario, robot, compiled, states, summary = record_states(spec_path, scenario_path, args.codegen)
    if args.states == "noisy":
        states = noisy_states(robot, states)
    controller = Controller(compiled, robot, scenario=scenario)
    q0, v0, _ = states[0]
    controller.reset(RobotState(q0, v0))
    target = controller.references.targets["target"][0].copy()
    reach_kp = next(t.kp for _, t in compiled_tasks(scenario, spec_path) if getattr(t, "label", "") == "reach")
    peer = PlacoTalos(robot, compiled, q0, v0, target, reach_kp)
    balance = next((i for i, lv in enumerate(compiled.levels) if any(t.kind == "capture_point" for t in lv.tasks)),
                   None)
    n = len(states)

    cpu = {"lexstack": [], "placo": []}

    def run_lex(k):
        q, v, t = states[k]
        c0, t0 = time.thread_time(), time.perf_counter()
        step = controller.step(RobotState(q, v), None, time_s=t)
        t1 = time.perf_counter()
        cpu["lexstack"].append(time.thread_time() - c0)
        return t1 - t0, step

    def run_placo(k):
        q, v, _ = states[k]
        peer.set_state(q, v)
        c0, t0 = time.thread_time(), time.perf_counter()
        res = peer.tick()
        t1 = time.perf_counter()
        cpu["placo"].append(time.thread_time() - c0)
        return t1 - t0, res

    # warm-up (first calls allocate), untimed
    for k in range(min(n, 20)):
        run_lex(k)
        run_placo(k)
    cpu["lexstack"].clear()
    cpu["placo"].clear()

    ours, theirs, lex_timings = [], [], []
    status_counts = {s.value: 0 for s in StepStatus}
    qp_solves = {}
    cp_active = 0
    placo_ok = 0
    for rep in range(args.repeats):
        controller.reset(RobotState(q0, v0))
        for b, start in enumerate(range(0, n, args.batch)):
            ks = range(start, min(n, start + args.batch))
            order = (0, 1) if (b + rep) % 2 == 0 else (1, 0)
            batch_steps, batch_res = {}, {}
            for who in order:
                for k in ks:
                    if who == 0:
                        dt_, step = run_lex(k)
                        ours.append(dt_)
                        lex_timings.append((step.timings.pack, step.timings.evaluate, step.timings.solve))
                        if rep == 0:
                            batch_steps[k] = (step.status, step.qp_solves, _cp_active(step, balance))
                    else:
                        dt_, res = run_placo(k)
                        theirs.append(dt_)
                        if rep == 0:
                            batch_res[k] = res.success
            if rep == 0:
                for k in ks:
                    st, nqp, act = batch_steps[k]
                    status_counts[st.value] += 1
                    qp_solves[nqp] = qp_solves.get(nqp, 0) + 1
                    cp_active += act
                    placo_ok += batch_res[k]
    o, m = stats(ours), stats(theirs)
    lt = np.asarray(lex_timings) * 1e6
    return {
        "spec": spec_name, "scenario": Path(scenario_path).stem, "ticks": n, "repeats": args.repeats,
        "states": ("replayed through a state estimator's noise: " + ESTIMATOR.describe()) if args.states == "noisy"
                  else "as recorded (the simulation's exact states)",
        "batch": args.batch, "recording": {k: summary.get(k) for k in ("ticks", "fell", "task_error_mm",
                                                                       "relaxed_ticks", "fallback_ticks")},
        "lexstack": {**o, "cpu": stats(cpu["lexstack"]), "hierarchy": f"strict, {len(compiled.levels)} levels",
                     "solver": controller.solver.name,
                     "codegen": bool(compiled.codegen_library),
                     "step_timings_median_us": {"pack": round(float(np.median(lt[:, 0])), 2),
                                                "evaluate": round(float(np.median(lt[:, 1])), 2),
                                                "solve": round(float(np.median(lt[:, 2])), 2)},
                     "statuses": status_counts, "qp_solves_per_tick": {str(k): v for k, v in sorted(qp_solves.items())},
                     "ticks_with_active_capture_point_rows": int(cp_active),
                     "solved_strict_hierarchy_with_capture_point_rows":
                         bool(status_counts["ok"] + status_counts["relaxed"] == n and balance is not None),
                     "problem": lexstack_sizes(compiled)},
        "placo": {**m, "cpu": stats(cpu["placo"]), "hierarchy": "weighted, 1 QP", "version": version("placo"),
                  "successes": int(placo_ok),
                  "problem": peer.sizes()},
        "ratio": round(o["median_us"] / m["median_us"], 3),
        "ratio_p10": round(o["p10_us"] / m["p10_us"], 3), "ratio_p90": round(o["p90_us"] / m["p90_us"], 3),
        "equivalence_check": equivalence_check(spec_path, scenario_path, states, peer, args.codegen),
    }


def equivalence_check(spec_path: str, scenario_path: str, states, peer: "PlacoTalos", codegen: bool,
                      every: int = 10) -> dict:
    """Untimed: how close PlaCo's problem is to lexstack's once the rows PlaCo cannot express are left out
    (capture point, acceleration limits): relative difference of the accelerations q̈ on every
    ``every``-th state."""
    from lexstack.runtime.controller import Controller, RobotState
    from lexstack.runtime.loading import prepare

    _, scenario, robot, compiled = prepare(spec_path, scenario_path, ("capture_point", "acceleration_limits"),
                                           codegen)
    controller = Controller(compiled, robot, scenario=scenario)
    q0, v0, _ = states[0]
    controller.reset(RobotState(q0, v0))
    lo, hi = robot.position_limits()
    limited = np.array([not n.startswith("gripper") for n in robot.joints])
    rel, past, absd, norm = [], [], [], []
    for q, v, t in states[::every]:
        step = controller.step(RobotState(q, v), None, time_s=t)
        peer.set_state(q, v)
        res = peer.tick()
        if not (step.ok and res.success):
            continue
        a, b = step.x[:robot.nv], np.asarray(res.qdd)
        rel.append(np.linalg.norm(a - b) / max(np.linalg.norm(a), 1e-9))
        absd.append(np.linalg.norm(a - b))
        norm.append(np.linalg.norm(a))
        jq = robot.joint_positions(q)
        past.append(bool(np.any(limited & ((jq > hi) | (jq < lo)))))
    rel, past = np.asarray(rel), np.asarray(past, dtype=bool)

    def q_(a, pct):
        return round(float(np.percentile(a, pct)), 4) if a.size else None

    return {"lexstack_disabled": ["capture_point", "acceleration_limits"], "states": int(rel.size),
            "qdd_rel_difference_median": q_(rel, 50), "qdd_rel_difference_p90": q_(rel, 90),
            "qdd_abs_difference_median_rad_s2": q_(np.asarray(absd), 50),
            "qdd_abs_difference_p90_rad_s2": q_(np.asarray(absd), 90),
            "lexstack_qdd_norm_median_rad_s2": q_(np.asarray(norm), 50),
            "states_with_a_joint_past_its_limit": int(past.sum()),
            "qdd_rel_difference_median_within_limits": q_(rel[~past], 50),
            "qdd_rel_difference_p90_within_limits": q_(rel[~past], 90),
            "past_limit_note": "a joint past its limit (by round-off of the simulation) gets PlaCo's outward "
                               f"acceleration of at least qdd_safe = {QDD_SAFE:g} rad/s^2; lexstack's row asks only "
                               "for the acceleration that brings it back within one period",
            "note": "the rest differs by the soles' yaw-moment rows, the force regularisation and the "
                    "joint-limit form; torques also differ by the (free) split of the internal forces"}


def compiled_tasks(scenario, spec_path):
    """The spec's tasks after the scenario's overrides (reach kp)."""
    from lexstack.runtime.loading import check_together
    spec, _, _ = check_together(spec_path, scenario)
    return spec.tasks()


def _cp_active(step, balance) -> int:
    """1 when a capture-point row of the balance level is at its bound (within 1e-6) on this tick."""
    if balance is None or step.x is None:
        return 0
    r = step.levels[balance]
    ax = r.A @ step.x
    return int(bool(np.any(ax >= r.ub - 1e-6)))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--json", action="store_true")
    p.add_argument("--codegen", action="store_true", help="use lexstack's generated C for the rows")
    p.add_argument("--repeats", type=int, default=3, help="passes over the replayed states")
    p.add_argument("--batch", type=int, default=50, help="states per batch (lexstack and PlaCo alternate)")
    p.add_argument("--spec", action="append",
                   help=f"spec(s) to run: {' or '.join(SPECS)} (default: both), or the path of a variant of one "
                        "(the same robot, contacts and tasks; PlaCo solves the bundled problem)")
    p.add_argument("--scenario", default=str(ROOT / "specs" / "scenarios" / "balance-test2.yaml"))
    p.add_argument("--states", choices=("noisy", "recorded"), default="noisy",
                   help="replay the recorded states through a state estimator's noise (default: 0.1 mm / 1 mrad on "
                        "the base, 1 mrad on the joints, 1 mrad/s on velocities, seeded) or as recorded")
    args = p.parse_args(argv)
    for name in args.spec or ():
        if name not in SPECS and not Path(name).is_file():
            p.error(f"--spec {name}: neither {' nor '.join(SPECS)} nor a file")
    from lexstack.runtime.threads import limit_blas_threads
    limit_blas_threads(1)       # as the CLI does: a tick's matrices are small (docs/api.md, Threads)

    try:
        import placo  # noqa: F401
    except ImportError:
        print("placo is not installed: pip install placo", file=sys.stderr)
        return 2

    report = {"problem": "Talos torque-mode balance + right-hand reach (balance-test2), two 6D sole contacts mu 0.3, "
                         "torque/joint/velocity limits, reach kp 40, posture kp 30 weight 1e-2",
              "machine": machine_info(), "placo_version": version("placo"),
              "placo_cannot_express": PLACO_CANNOT_EXPRESS, "specs": {}}
    for name in args.spec or SPECS:
        report["specs"][name] = bench_spec(name, args.scenario, args)
    report["ratio"] = {name: r["ratio"] for name, r in report["specs"].items()}
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        for name, r in report["specs"].items():
            lo, pl = r["lexstack"], r["placo"]
            print(f"{name} ({r['ticks']} states x {r['repeats']}, {r['states']}):")
            print(f"  lexstack ({lo['hierarchy']}, {lo['problem']['capture_point_rows']} capture-point rows): "
                  f"median {lo['median_us']} us [p10 {lo['p10_us']}, p90 {lo['p90_us']}, p99 {lo['p99_us']}, "
                  f"max {lo['max_us']}], CPU median {lo['cpu']['median_us']} p99 {lo['cpu']['p99_us']}, "
                  f"statuses {lo['statuses']}")
            print(f"  placo {pl['version']} (weighted QP, no capture point): median {pl['median_us']} us "
                  f"[p10 {pl['p10_us']}, p90 {pl['p90_us']}, p99 {pl['p99_us']}, max {pl['max_us']}], "
                  f"{pl['successes']} successes")
            print(f"  ratio lexstack / placo (median): {r['ratio']}")
    return 0




if __name__ == "__main__":
    sys.exit(main())
