"""The tick loop: read state and sensors, evaluate the compiled stack, solve the hierarchy,
apply the command, step MuJoCo, log.

Faults never end a run. Each is detected, counted in the summary and logged, and
the tick applies the **fallback command** (docs/runtime.md):

* velocity mode — hold: zero joint velocity;
* torque mode — repeat the last valid torque command (gravity-compensating torques
  of the controller's model when there is none yet).

Faults: a sensor reading that is NaN, inf, negative or stale; non-finite rows from
the compiled function; a QP solver failure; hard levels that cannot be met.
A soft level that cannot be met is not a fault: the hierarchy returns the
least-violation compromise and the tick is counted as *relaxed*.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from lexstack.compiler.inputs import TickInputs, perturbed_model
from lexstack.compiler.robots import RobotModel
from lexstack.compiler.stack import CompiledStack
from lexstack.dsl import scenario as SC

from .hqp import HQPSolver, LevelProblem
from .references import References
from .sensing import SkinSensing
from .world import World, build_world

log = logging.getLogger("lexstack.runtime")

STATUS_OK, STATUS_RELAXED, STATUS_FALLBACK = 0, 1, 2


@dataclass
class RunOptions:
    backend: str = "daqp"
    physics_dt: float | None = None
    stop_on_fall: bool = True
    clearance: bool = True
    detailed_log: bool = True               # CoM / capture point traces (plots); sweeps turn it off
    mass_errors: np.ndarray | None = None   # per body relative errors of the controller's model
    com_errors: np.ndarray | None = None    # per body CoM offsets (body frame, m)


@dataclass
class RunResult:
    summary: dict
    log: dict = field(default_factory=dict)


def sample_model_errors(robot: RobotModel, mass: float, com: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Uniform errors of the controller's model (thesis §3.5.1): per body mass within ±mass
    (relative to the true value) and CoM within ±com per axis (m). Bodies without mass get none."""
    rng = np.random.default_rng(seed)
    nb = robot.model.njoints - 1
    masses = np.array([robot.model.inertias[j].mass for j in range(1, robot.model.njoints)])
    me = rng.uniform(-mass, mass, nb) * (masses > 0)
    ce = rng.uniform(-com, com, (nb, 3)) * (masses > 0)[:, None]
    return me, ce


class Simulation:
    """One run of a compiled stack in a scenario."""

    def __init__(self, compiled: CompiledStack, robot: RobotModel, scenario: SC.Scenario | None,
                 options: RunOptions | None = None, world: World | None = None):
        self.compiled = compiled
        self.robot = robot
        self.scenario = scenario
        self.options = options or RunOptions()
        self.world = world or build_world(robot, compiled, scenario, self.options.physics_dt)
        self.solver = HQPSolver(self.options.backend, damping=compiled.damping)
        model = robot.model
        if self.options.mass_errors is not None or self.options.com_errors is not None:
            model = perturbed_model(robot, self.options.mass_errors, self.options.com_errors)
        self.inputs = TickInputs(compiled, robot, model)
        self.torque = compiled.mode == "torque"
        self._body_ids: dict[str, int] = {}

    # -- setup -----------------------------------------------------------------------------
    def initial_configuration(self) -> np.ndarray:
        robot, sc = self.robot, self.scenario
        if sc is not None and sc.initial is not None:
            if sc.initial.state is not None:
                return robot.posture(sc.initial.state)
            return robot.configuration(np.asarray(sc.initial.q, dtype=float))
        if sc is not None and sc.trajectory is not None:
            return robot.configuration(np.asarray(sc.trajectory.waypoints[0].q, dtype=float))
        return robot.neutral()

    # -- the run ------------------------------------------------------------------------------
    def run(self, duration: float | None = None, progress=None) -> RunResult:
        c, w, robot = self.compiled, self.world, self.robot
        sc = self.scenario
        dt = c.dt
        T = duration if duration is not None else (sc.duration if sc is not None else 5.0)
        ticks = int(round(T / dt))
        q0 = self.initial_configuration()
        w.set_state(q0)
        self.inputs.reset(q0)
        refs = References(c, robot, sc, q0)
        sensing = SkinSensing(w, {g: len(cells) for g, cells in c.cells.items()}, sc)
        n_act = robot.n_actuated
        pushes = self._pushes()

        damper_rows = [(li, t) for li, lv in enumerate(c.levels) for t in lv.tasks if t.kind == "velocity_damper"]
        self._support_z = 0.0
        reach = self._reach_task()
        L = _Log(ticks, n_act, {g: len(cells) for g, cells in c.cells.items()},
                 sum(t.stop - t.start for _, t in damper_rows))
        counters = dict(solver_failures=0, fallback_ticks=0, relaxed_ticks=0, sensor_fault_ticks=0, stalls=0,
                        hard_infeasible=0, nonfinite_rows=0)
        last_tau = None
        fell, fall_time, fall_reason = False, None, None
        contact_ticks = 0
        min_clearance = np.inf
        k = 0
        for k in range(ticks):
            t = k * dt
            tick0 = time.perf_counter()
            q, v = w.state()
            distances, raw, faults = sensing.read(t, k)
            jrefs = refs.joint_refs(t)
            fallback_reason = None
            if faults:
                counters["sensor_fault_ticks"] += 1
                fallback_reason = "sensor fault: " + ", ".join(f"{f.group}[{f.cell}] {f.kind}" for f in faults[:3])
            p = self.inputs.pack(q, v, distances, jrefs, refs.targets)
            t_pack = time.perf_counter()
            rows = c.evaluate_flat(p)
            t_eval = time.perf_counter()
            x = None
            status = STATUS_OK
            result = None
            if fallback_reason is None:
                if not all(np.isfinite(r.A).all() and not np.isnan(r.lb).any() and not np.isnan(r.ub).any()
                           for r in rows):
                    counters["nonfinite_rows"] += 1
                    fallback_reason = "non-finite rows"
                else:
                    result = self.solver.solve([LevelProblem(r.A, r.lb, r.ub, r.eq, r.hard, r.name) for r in rows],
                                               c.n)
                    if result.x is None:
                        counters["solver_failures"] += 1
                        if result.reason == "hard_infeasible":
                            counters["hard_infeasible"] += 1
                        fallback_reason = f"solver: {result.message}"
                    else:
                        x = result.x
                        if result.stalled:
                            counters["stalls"] += 1
                        if result.status == "relaxed":
                            counters["relaxed_ticks"] += 1
                            status = STATUS_RELAXED
            t_solve = time.perf_counter()
            # command
            if x is not None:
                if self.torque:
                    At, bt = c.command_map()
                    cmd = At @ x + bt
                    last_tau = cmd
                else:
                    cmd = x[robot.base_nv:]
            else:
                counters["fallback_ticks"] += 1
                status = STATUS_FALLBACK
                if L.n_fallback_logged < 20:
                    log.warning("t=%.3f s: fallback command (%s)", t, fallback_reason)
                L.n_fallback_logged += 1
                if self.torque:
                    cmd = last_tau if last_tau is not None else self._gravity_torque(q)
                else:
                    cmd = np.zeros(n_act)
            w.apply(cmd)
            tick1 = time.perf_counter()
            # log
            L.t[k] = t
            L.q[k] = q[robot.base_nq:]
            L.cmd[k] = cmd
            if refs.trajectories or jrefs:
                first = next(iter(refs.trajectories)) if refs.trajectories else "initial"
                L.q_ref[k] = jrefs[first][0]
            for g, d in raw.items():
                L.dist[g][k] = d
            if damper_rows and x is not None:
                parts_rate, parts_bound = [], []
                for li, task in damper_rows:
                    r = rows[li]
                    parts_rate.append(r.A[task.start:task.stop] @ x)
                    parts_bound.append(r.ub[task.start:task.stop])
                L.damper_rate[k] = np.concatenate(parts_rate)
                L.damper_bound[k] = np.concatenate(parts_bound)
            L.status[k] = status
            L.t_eval[k] = t_eval - tick0
            L.t_pack[k] = t_pack - tick0
            L.t_solve[k] = t_solve - t_eval
            L.t_total[k] = tick1 - tick0
            if result is not None:
                L.qp_solves[k] = result.qp_solves
            # physics
            w.step(t, pushes)
            ncon = w.robot_obstacle_contacts()
            L.contacts[k] = ncon
            contact_ticks += ncon > 0
            if self.options.clearance and w.obstacle_geoms.size:
                cl = w.clearance()
                L.clearance[k] = cl
                min_clearance = min(min_clearance, cl)
            if reach is not None:
                L.reach_pos[k] = self._frame_position(reach[0])
            if self.torque and w.floating and self.options.detailed_log:
                self._log_balance(L, k, q, v)
            if self.torque and w.floating:
                why = self._fallen()
                if why is not None and not fell:
                    fell, fall_time, fall_reason = True, t + dt, why
                    if self.options.stop_on_fall:
                        k += 1
                        break
            if progress is not None:
                progress(k + 1, ticks)
        else:
            k = ticks
        n_done = k
        L.trim(n_done)
        if self.torque and w.floating:
            L.support_polygon = self._support_points(q0)
            if reach is not None:
                L.target = np.tile(refs.targets[reach[1]][0], (n_done, 1))
        summary = self._summary(L, counters, n_done, contact_ticks, min_clearance, refs, fell, fall_time, fall_reason,
                                reach)
        return RunResult(summary, L.as_dict())

    # -- helpers --------------------------------------------------------------------------------
    def _pushes(self):
        import mujoco
        out = []
        for p in (self.scenario.perturbations if self.scenario is not None else ()):
            bid = mujoco.mj_name2id(self.world.model, mujoco.mjtObj.mjOBJ_BODY, p.body)
            out.append((bid, np.asarray(p.force), p.at, p.duration))
        return tuple(out)

    def _gravity_torque(self, q: np.ndarray) -> np.ndarray:
        model = self.inputs.model
        g = pin.computeGeneralizedGravity(model, model.createData(), q)
        return g[self.robot.base_nv:]

    def _reach_task(self):
        """(frame, target) of the first frame_position task, for task time and error."""
        frames = self.compiled.extras.get("target_frames", {})
        for target, fs in frames.items():
            return fs[0], target
        return None

    def _frame_position(self, frame: str) -> np.ndarray:
        import mujoco
        w = self.world
        if frame not in self._body_ids:
            self._body_ids[frame] = mujoco.mj_name2id(w.model, mujoco.mjtObj.mjOBJ_BODY, frame)
        bid = self._body_ids[frame]
        if bid >= 0:
            return w.data.xpos[bid].copy()
        q, _ = w.state()
        data = self.robot.model.createData()
        pin.framesForwardKinematics(self.robot.model, data, q)
        return data.oMf[self.robot.frame_id(frame)].translation.copy()

    def _support_points(self, q0: np.ndarray) -> np.ndarray:
        """World positions of every contact corner at the start (the feet do not move), (k, 3)."""
        data = self.robot.model.createData()
        pin.framesForwardKinematics(self.robot.model, data, q0)
        pts = []
        for c in self.compiled.contacts.values():
            M = data.oMf[self.robot.frame_id(c["frame"])]
            pts += [M.act(np.asarray(p, dtype=float)) for p in c["corners"]]
        return np.array(pts)

    def _log_balance(self, L, k: int, q: np.ndarray, v: np.ndarray) -> None:
        """Estimated (controller model) and true (simulator) CoM and capture point, world xy [m]."""
        model = self.inputs.model
        data = self.inputs.data
        c_est = np.array(data.com[0]) if k else np.array(pin.centerOfMass(model, data, q))
        vc_est = np.array(data.vcom[0]) if k else np.zeros(3)
        true_model = self.robot.model
        td = self._true_data if hasattr(self, "_true_data") else true_model.createData()
        self._true_data = td
        pin.centerOfMass(true_model, td, q, v)
        c_true, vc_true = np.array(td.com[0]), np.array(td.vcom[0])
        g = 9.81
        z = self._support_z
        for name, c, vc in (("est", c_est, vc_est), ("true", c_true, vc_true)):
            omega = np.sqrt(g / max(c[2] - z, 1e-3))
            getattr(L, f"com_{name}")[k] = c[:2]
            getattr(L, f"cp_{name}")[k] = c[:2] + vc[:2] / omega

    def _fallen(self) -> str | None:
        """Fall test (docs/balance.md): base too low, a sole tilted, or another body on the floor."""
        import mujoco
        w = self.world
        fall = self.scenario.fall if self.scenario is not None else SC.Fall()
        if w.data.qpos[2] < fall.base_height:
            return f"base height {w.data.qpos[2]:.3f} m < {fall.base_height:.3f} m"
        # a sole's tilt is the angle between its z axis and the world's: arccos of R[2, 2]
        cos_tilt = w.data.geom_xmat[w.sole_geoms, 8]
        if cos_tilt.size and cos_tilt.min() < np.cos(fall.foot_tilt):
            i = int(np.argmin(cos_tilt))
            tilt = float(np.arccos(np.clip(cos_tilt[i], -1, 1)))
            return f"sole {w.model.geom(int(w.sole_geoms[i])).name} tilted {np.degrees(tilt):.1f} deg"
        if w.non_sole_floor_contacts():
            return "a body other than the soles touches the floor"
        return None

    def _summary(self, L, counters, n, contact_ticks, min_clearance, refs, fell, fall_time, fall_reason, reach):
        c = self.compiled
        dt = c.dt
        s: dict = {"ticks": int(n), "sim_time_s": round(n * dt, 6), "mode": c.mode, "robot": c.robot,
                   "solver": self.solver.name}
        dmins = []
        for g, arr in L.dist.items():
            a = arr[:n]
            rng = c.cells[g][0].range if c.cells[g] else np.inf
            valid = np.where((a >= 0) & np.isfinite(a), a, rng)
            dmins.append(valid.min() if valid.size else rng)
        s["min_distance_m"] = float(min(dmins)) if dmins else None
        s["contacts"] = int(contact_ticks)
        s["min_clearance_m"] = float(min_clearance) if np.isfinite(min_clearance) else None
        goal = refs.goal()
        if goal is not None and n:
            s["final_joint_error_rad"] = float(np.abs(L.q[n - 1] - goal).max())
        else:
            s["final_joint_error_rad"] = None
        s.update({k: int(v) for k, v in counters.items()})
        s["sensor_faults"] = s.pop("sensor_fault_ticks")
        if L.damper_rate.shape[1] and n:
            viol = np.maximum(L.damper_rate[:n] - L.damper_bound[:n], 0)
            s["damper_max_violation_mps"] = float(viol.max())
        for name, arr in (("evaluate", L.t_eval), ("solve", L.t_solve), ("total", L.t_total)):
            a = arr[:n] * 1e6
            if a.size:
                s[f"{name}_median_us"] = round(float(np.median(a)), 2)
                s[f"{name}_p99_us"] = round(float(np.percentile(a, 99)), 2)
        if self.scenario is not None and self.scenario.phases:
            s["phases"] = [self._phase_summary(L, ph, n) for ph in self.scenario.phases]
        if c.mode == "torque":
            s["fell"] = bool(fell)
            s["fall_time_s"] = fall_time
            s["fall_reason"] = fall_reason
            if reach is not None and n:
                tt, err = _task_metrics(L.t[:n], L.reach_pos[:n], refs.targets[reach[1]][0])
                s["task_time_s"] = tt
                s["task_error_mm"] = err
        return s

    def _phase_summary(self, L, ph, n) -> dict:
        t = L.t[:n]
        m = (t >= ph.start) & (t < ph.end)
        out = {"name": ph.name, "ticks": int(m.sum()), "relaxed_ticks": int((L.status[:n][m] == STATUS_RELAXED).sum()),
               "fallback_ticks": int((L.status[:n][m] == STATUS_FALLBACK).sum())}
        if L.damper_rate.shape[1] and m.any():
            viol = np.maximum(L.damper_rate[:n][m] - L.damper_bound[:n][m], 0)
            out["damper_max_violation_mps"] = float(viol.max())
        return out


def _task_metrics(t: np.ndarray, pos: np.ndarray, target: np.ndarray, settle_speed=0.01, settle_time=0.25):
    """Task time: start of the first window of ``settle_time`` where the hand moves slower than
    ``settle_speed`` (after it started moving); task error: final hand-target distance [mm]."""
    err = float(np.linalg.norm(pos[-1] - target) * 1000)
    if len(t) < 3:
        return float(t[-1]), err
    dt = t[1] - t[0]
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / dt
    moving = np.nonzero(speed > 5 * settle_speed)[0]
    if not moving.size:
        return float(t[-1]), err
    win = int(round(settle_time / dt))
    slow = speed < settle_speed
    for i in range(moving[0], len(slow) - win + 1):
        if slow[i: i + win].all():
            return float(t[i]), err
    return float(t[-1] + dt), err


class _Log:
    def __init__(self, ticks: int, n: int, groups: dict[str, int], n_damper: int):
        self.t = np.zeros(ticks)
        self.q = np.zeros((ticks, n))
        self.q_ref = np.full((ticks, n), np.nan)
        self.cmd = np.zeros((ticks, n))
        self.dist = {g: np.full((ticks, m), -1.0) for g, m in groups.items()}
        self.damper_rate = np.zeros((ticks, n_damper))
        self.damper_bound = np.zeros((ticks, n_damper))
        self.status = np.zeros(ticks, dtype=np.int8)
        self.contacts = np.zeros(ticks, dtype=np.int32)
        self.clearance = np.full(ticks, np.nan)
        self.reach_pos = np.full((ticks, 3), np.nan)
        self.com_est = np.full((ticks, 2), np.nan)
        self.com_true = np.full((ticks, 2), np.nan)
        self.cp_est = np.full((ticks, 2), np.nan)
        self.cp_true = np.full((ticks, 2), np.nan)
        self.t_eval = np.zeros(ticks)
        self.t_pack = np.zeros(ticks)
        self.t_solve = np.zeros(ticks)
        self.t_total = np.zeros(ticks)
        self.qp_solves = np.zeros(ticks, dtype=np.int16)
        self.n_fallback_logged = 0

    def trim(self, n: int) -> None:
        for k, v in list(vars(self).items()):
            if isinstance(v, np.ndarray):
                setattr(self, k, v[:n])
        self.dist = {g: a[:n] for g, a in self.dist.items()}

    def as_dict(self) -> dict:
        out = {k: v for k, v in vars(self).items() if isinstance(v, np.ndarray)}
        for g, a in self.dist.items():
            out[f"dist_{g}"] = a
        return out
