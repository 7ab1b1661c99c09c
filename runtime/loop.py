"""The simulation loop: MuJoCo plays the robot, :class:`~lexstack.runtime.controller.Controller`
ticks. Each control period reads the state and the simulated skin, calls
``Controller.step``, applies its command, steps the physics and logs.

Faults never end a run: the controller handles them with its documented fallback
command and counts them (see :mod:`lexstack.runtime.controller`). The simulated skin
is a driver with MuJoCo's rangefinder convention (−1: no hit); it turns readings that
driver could not produce — NaN, inf, negative other than −1, or stale for more than
two ticks — into NaN, which the controller treats as a sensor fault.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from lexstack.compiler.inputs import perturbed_model
from lexstack.compiler.robots import RobotModel
from lexstack.compiler.stack import CompiledStack
from lexstack.dsl import scenario as SC

from .controller import Controller, RobotState, Step, StepStatus
from .noise import StateNoise
from .loading import sample_model_errors  # noqa: F401  (re-exported for older callers)
from .planning import PlanningOptions
from .sensing import SkinSensing
from .world import CLEARANCE_CUTOFF, World, build_world

#: per-tick status codes of the log (``status`` column)
STATUS_CODES = {StepStatus.OK: 0, StepStatus.RELAXED: 1, StepStatus.FALLBACK: 2, StepStatus.FAILED: 2}
STATUS_RELAXED, STATUS_FALLBACK = 1, 2


#: a long run reports the process's peak resident memory every this many simulated seconds
RSS_EVERY_S = 300.0


def _peak_rss_mb() -> float:
    """Peak resident set size of this process so far [MB] (Linux reports ru_maxrss in KB)."""
    import resource
    return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)


@dataclass
class RunOptions:
    backend: str = "daqp"
    physics_dt: float | None = None
    stop_on_fall: bool = True
    clearance: bool = True
    detailed_log: bool = True               # CoM / capture point traces (plots); sweeps turn it off
    mass_errors: np.ndarray | None = None   # per body relative errors of the controller's model
    com_errors: np.ndarray | None = None    # per body CoM offsets (body frame, m)
    #: when a planning query's answer reaches the robot (plan_worker.CLOCKS; ``realtime`` uses arrival)
    plan_clock: str = "modelled"
    plan_worker: str = "process"            # where queries run (plan_worker.WORKERS)
    #: pace the loop to the wall clock (one tick per control period) with the planner really beside it
    realtime: bool = False
    #: keep only the last this many ticks of the per-tick log (the summary still covers every tick);
    #: None: the whole run
    log_ticks: int | None = None
    #: a directory the kept ticks are appended to whenever the ring is full, so that the run's whole log
    #: is there at the end (read back as memory maps) while memory stays bounded; needs ``log_ticks``
    log_stream: str | None = None
    #: noise on the state the controller reads (a state estimator's; the physics is unchanged), or None
    state_noise: StateNoise | None = None


@dataclass
class RunResult:
    summary: dict
    log: dict = field(default_factory=dict)


GRAVITY = 9.81      # m/s^2


def capture_point(com: np.ndarray, com_velocity: np.ndarray, support_z: float) -> np.ndarray:
    """Instantaneous capture point ξ = c_xy + ċ_xy / ω, ω = sqrt(g / (c_z − z)), world xy [m], from
    the CoM (3, m), its velocity (3, m/s) and the height of the support (m)."""
    omega = np.sqrt(GRAVITY / max(com[2] - support_z, 1e-3))
    return com[:2] + com_velocity[:2] / omega


class Simulation:
    """One run of a compiled stack in a scenario: a MuJoCo world around a Controller."""

    def __init__(self, compiled: CompiledStack, robot: RobotModel, scenario: SC.Scenario | None,
                 options: RunOptions | None = None, world: World | None = None,
                 controller: Controller | None = None):
        self.compiled = compiled
        self.robot = robot
        self.scenario = scenario
        self.options = options or RunOptions()
        self.world = world or build_world(robot, compiled, scenario, self.options.physics_dt)
        if controller is None:
            model = None
            if self.options.mass_errors is not None or self.options.com_errors is not None:
                model = perturbed_model(robot, self.options.mass_errors, self.options.com_errors)
            o = self.options
            planning = PlanningOptions("arrival" if o.realtime else o.plan_clock, o.plan_worker)
            controller = Controller(compiled, robot, scenario=scenario, solver=o.backend, model=model,
                                    planning=planning)
        self.controller = controller
        self.torque = compiled.mode == "torque"
        self._body_ids: dict[str, int] = {}
        self._sensing: SkinSensing | None = None     # the last run's skin (its models' dropouts)

    # -- setup -----------------------------------------------------------------------------
    def initial_configuration(self) -> np.ndarray:
        return self.initial_configuration_of(self.robot, self.scenario)

    @staticmethod
    def initial_configuration_of(robot: RobotModel, sc: SC.Scenario | None) -> np.ndarray:
        """Where a run of ``sc`` starts (pinocchio q): its initial posture or q, its trajectory's
        first waypoint, or the robot's neutral configuration."""
        if sc is not None and sc.initial is not None:
            if sc.initial.state is not None:
                return robot.posture(sc.initial.state)
            return robot.configuration(np.asarray(sc.initial.q, dtype=float))
        if sc is not None and sc.trajectory is not None:
            from .references import waypoint_positions
            first = waypoint_positions(sc.trajectory.waypoints[:1], robot, robot.joint_positions(robot.neutral()))[0]
            return robot.configuration(first)
        return robot.neutral()

    #: a floating robot whose soles start farther than this from the floor is moved onto it [m]
    FLOOR_PLACEMENT_TOL = 1e-4

    def _resting_on_floor(self, q0: np.ndarray) -> np.ndarray:
        """A floating robot starts with its lowest sole or foot on the floor: the base is moved
        vertically by the gap when it exceeds FLOOR_PLACEMENT_TOL (an SRDF posture whose feet float
        a few mm above the floor would start with a drop the controller's contacts do not know of)."""
        w = self.world
        low = w.lowest_sole_point() if self.robot.floating and w.floor_geom >= 0 else None
        if low is None or abs(low) <= self.FLOOR_PLACEMENT_TOL:
            return q0
        q0 = q0.copy()
        q0[2] -= low
        w.set_state(q0)
        return q0

    # -- the run ------------------------------------------------------------------------------
    def run(self, duration: float | None = None, progress=None) -> RunResult:
        c, w, sc = self.compiled, self.world, self.scenario
        T = duration if duration is not None else (sc.duration if sc is not None else 5.0)
        ticks = int(round(T / c.dt))
        q0 = self.initial_configuration()
        w.set_state(q0)
        q0 = self._resting_on_floor(q0)
        self._base_z0 = float(q0[2]) if self.robot.floating else 0.0     # the fall test's reference height
        self.controller.reset(RobotState(q0, np.zeros(self.robot.nv)))
        sensing = self._sensing = SkinSensing(w, {g: len(cells) for g, cells in c.cells.items()}, sc,
                                              ranges={g: cells[0].range for g, cells in c.cells.items() if cells},
                                              dt=c.dt)
        monitored = watched_rows(c)
        self._support_z = 0.0
        reach = self._reach_task()
        L = _Log(ticks, self.robot.n_actuated, {g: len(cells) for g, cells in c.cells.items()},
                 {key: sum(len(rows) for _, rows in parts) for key, parts in monitored.items()},
                 self.options.log_ticks, self._phases(), self.options.log_stream, watched_gauges(c))
        watch = _Watch(self, reach)
        pushes = self._pushes()
        n_done = 0
        rss_every = max(1, int(round(RSS_EVERY_S / c.dt)))
        self._peak_rss = {}
        pace = _Pacer(c.dt) if self.options.realtime else None
        noisy = (self.options.state_noise.sampler(self.robot.model, self.robot.floating)
                 if self.options.state_noise is not None else None)
        self._wall0 = time.monotonic()
        try:
            for k in range(ticks):
                t = k * c.dt
                q, v = w.state()
                distances, raw = sensing.read(t, k)
                refs = self.controller.references
                if refs.planned and self.controller.planning.clock != "arrival":
                    refs.settle(t)              # the simulation's wait for a query's outcome: not the tick's
                read = RobotState(*noisy(q, v)) if noisy is not None else RobotState(q, v)
                cpu0 = time.thread_time()
                step = self.controller.step(read, distances, time_s=t)
                L.cpu[k] = time.thread_time() - cpu0
                w.apply(step.command)
                L.record(k, t, self.robot.joint_positions(q), step, raw, self._joint_reference(t), monitored,
                         sensing.true_min())
                w.step(t, pushes)
                n_done = k + 1
                if watch.after_physics(L, k, t, q, v):
                    break
                if progress is not None:
                    progress(k + 1, ticks)
                if (k + 1) % rss_every == 0:
                    self._peak_rss[f"{(k + 1) * c.dt:g} s"] = _peak_rss_mb()
                if pace is not None:
                    pace.wait()
        finally:
            if self.controller.references is not None:
                self.controller.references.close()          # the planning workers stop with the run
        self._missed = pace.missed if pace is not None else None
        L.trim(n_done)
        if self.torque and w.floating:
            L.support_polygon = self._support_points(q0)
            if reach is not None:
                L.target = np.tile(self.controller.references.targets[reach[1]][0], (n_done, 1))
                L.reach_frame = np.array(reach[0])             # the frame driven to the target
        return RunResult(self._summary(L, n_done, watch, reach), L.as_dict())

    def _joint_reference(self, t: float) -> np.ndarray | None:
        """The logged joint reference: the first trajectory's, or the initial posture."""
        refs = self.controller.references
        if refs.trajectories:
            return next(iter(refs.trajectories.values()))(t)[0]
        return refs.constants["initial"]

    # -- helpers --------------------------------------------------------------------------------
    def _pushes(self):
        out = []
        for p in (self.scenario.perturbations if self.scenario is not None else ()):
            bid = mujoco.mj_name2id(self.world.model, mujoco.mjtObj.mjOBJ_BODY, p.body)
            out.append((bid, np.asarray(p.force), p.at, p.duration))
        return tuple(out)

    def _reach_task(self):
        """(frame, target) of the first task driving a frame to a target, for task time and error."""
        for target, frame in self.compiled.target_frames().items():
            if frame is not None:
                return frame, target
        return None

    def _frame_position(self, frame: str) -> np.ndarray:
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
            M = data.oMf[self.robot.frame_id(c.frame)]
            pts += [M.act(np.asarray(p, dtype=float)) for p in c.corners]
        return np.array(pts)

    def _log_balance(self, L, k: int, q: np.ndarray, v: np.ndarray) -> None:
        """Estimated (controller model) and true (simulator) CoM and capture point, world xy [m]."""
        model = self.controller.model
        if self.torque:
            data = self.controller.tick_inputs.data
            # the tick left the controller model's CoM and its Jacobian in data (not its velocity)
            c_est = np.array(data.com[0]) if k else np.array(pin.centerOfMass(model, data, q))
            vc_est = data.Jcom.dot(v) if k else np.zeros(3)
        else:                                      # velocity mode: the rows need no CoM, compute it
            ed = self._est_data if hasattr(self, "_est_data") else model.createData()
            self._est_data = ed
            pin.centerOfMass(model, ed, q, v)
            c_est, vc_est = np.array(ed.com[0]), np.array(ed.vcom[0])
        true_model = self.robot.model
        td = self._true_data if hasattr(self, "_true_data") else true_model.createData()
        self._true_data = td
        pin.centerOfMass(true_model, td, q, v)
        c_true, vc_true = np.array(td.com[0]), np.array(td.vcom[0])
        z = self._support_z
        i = L.slot(k)
        for name, c, vc in (("est", c_est, vc_est), ("true", c_true, vc_true)):
            getattr(L, f"com_{name}")[i] = c[:2]
            getattr(L, f"cp_{name}")[i] = capture_point(c, vc, z)

    def _fallen(self) -> str | None:
        """Fall test (docs/balance.md): base too low, a sole tilted, or another body on the floor."""
        w = self.world
        fall = self.scenario.fall if self.scenario is not None else SC.Fall()
        low = fall.base_height_for(self._base_z0)
        if w.data.qpos[2] < low:
            return f"base height {w.data.qpos[2]:.3f} m < {low:.3f} m"
        # a sole's tilt is the angle between its z axis and the world's: arccos of R[2, 2]
        soles = w.flat_soles                         # a point contact's ball may turn
        cos_tilt = w.data.geom_xmat[soles, 8]
        if cos_tilt.size and cos_tilt.min() < np.cos(fall.foot_tilt):
            i = int(np.argmin(cos_tilt))
            tilt = float(np.arccos(np.clip(cos_tilt[i], -1, 1)))
            return f"sole {w.model.geom(int(soles[i])).name} tilted {np.degrees(tilt):.1f} deg"
        if w.non_sole_floor_contacts():
            return "a body other than the soles touches the floor"
        return None

    def _summary(self, L, n: int, watch: "_Watch", reach) -> dict:
        c = self.compiled
        dt = c.dt
        s: dict = {"ticks": int(n), "sim_time_s": round(n * dt, 6), "mode": c.mode, "robot": c.robot,
                   "solver": self.controller.solver.name}
        dmins = [min(L.dist_min[g], c.cells[g][0].range if c.cells[g] else np.inf) for g in L.dist]
        s["min_distance_m"] = float(min(dmins)) if dmins else None
        if dmins:
            # the skin's true distances (before a scenario's skin models: noise, dropouts, lag)
            s["min_true_distance_m"] = float(L.true_min_run) if np.isfinite(L.true_min_run) else None
        sensing = self._sensing
        if sensing is not None and sensing.effects:
            s["skin_models"] = {g: e.describe() for g, e in sensing.effects.items()}
            s["skin_dropouts"] = int(sensing.dropouts)
        s["contacts"] = int(watch.contact_ticks)
        s["min_clearance_m"] = float(watch.min_clearance) if np.isfinite(watch.min_clearance) else None
        if s["min_clearance_m"] is not None:
            # the clearance is measured up to this distance: a value equal to it means "at least this far"
            s["clearance_cap_m"] = CLEARANCE_CUTOFF
        refs = self.controller.references
        goal = refs.goal()
        if goal is not None and n:
            err = L.last_q - goal
            cont = self.robot.continuous
            err[cont] = np.arctan2(np.sin(err[cont]), np.cos(err[cont]))     # continuous joints: shortest way
            s["final_joint_error_rad"] = float(np.abs(err).max())
        else:
            s["final_joint_error_rad"] = None
        counters = self.controller.counters
        for key in ("solver_failures", "fallback_ticks", "relaxed_ticks", "sensor_faults", "state_faults", "stalls",
                    "hard_infeasible", "nonfinite_rows", "held_returns"):
            s[key] = int(counters[key])
        solver = self.controller.solver
        s["backup_solves"] = int(solver.backup_solves)
        # how the relaxed ticks were solved: through the cascade, or in two QPs with a least violation
        # that was refined (exact) or kept from the first, damped QP (docs/runtime.md, "The relaxed tick")
        s["cascade_ticks"] = int(solver.cascade_ticks)
        s["least_violations_refined"] = int(solver.least_violation.refined)
        s["least_violations_unrefined"] = int(solver.least_violation.unrefined)
        s["least_violations_unsettled"] = int(solver.least_violation.unsettled)
        if self._peak_rss:
            s["peak_rss_mb"] = dict(self._peak_rss)      # the process's peak so far, every RSS_EVERY_S of sim time
        cycling = [r for r in refs.planned.values() if hasattr(r, "cycles")]
        if cycling:
            s["cycles"] = sum(r.cycles for r in cycling)
            s["held_s"] = round(sum(r.held_s for r in cycling), 3)
        planners = refs.replanners
        if planners:
            events = [e for p in planners.values() for e in p.events]
            s["plan_clock"] = self.controller.planning.clock
            s["plan_worker"] = self.controller.planning.worker
            s["replans"] = sum(p.replans for p in planners.values())
            s["plan_failures"] = sum(p.plan_failures for p in planners.values())
            s["replans_ahead"] = sum(e.outcome == "applied" and e.trigger == "ahead" for e in events)
            for outcome in ("dropped", "stale", "abandoned"):
                s[f"plans_{outcome}"] = sum(p.outcomes(outcome) for p in planners.values())
            latency = np.array([e.latency_s for e in events if e.outcome not in ("stale", "abandoned")])
            if latency.size:
                s["plan_latency_p50_s"] = round(float(np.median(latency)), 4)
                s["plan_latency_p99_s"] = round(float(np.percentile(latency, 99)), 4)
                s["plan_latency_max_s"] = round(float(latency.max()), 4)
            s["plan_in_flight_s"] = round(sum(p.in_flight_s for p in planners.values()), 3)
            s["plan_wait_s"] = round(sum(p.wait_s for p in planners.values()), 3)
            s["planning_s"] = round(sum(p.planning_s for p in planners.values()), 4)
            s["sensed_points"] = sum(len(p.sensed) for p in planners.values())
            s["plan_events"] = [dict(e.as_dict(), reference=name) for name, p in planners.items() for e in p.events]
        for key, value in L.viol_max.items():
            if L.rate[key].shape[1] and n:
                s[f"{key}_max_violation_{self._monitor_units[key]}"] = value
                s[f"{key}_violated_ticks"] = int(L.violated[key])
        for key, (name, unit, _, _) in L.gauges.items():
            # the smallest value its rows kept; None: never within the rows' reach (e.g. beyond influence)
            low = L.gauge_min[key]
            s[f"{name}_min_{unit}"] = float(low) if np.isfinite(low) else None
        for name, arr in (("evaluate", L.t_eval), ("solve", L.t_solve), ("total", L.t_total)):
            a = arr[:n].astype(float) * 1e6
            if a.size:
                s[f"{name}_median_us"] = round(float(np.median(a)), 2)
                s[f"{name}_p99_us"] = round(float(np.percentile(a, 99)), 2)
        if n:
            # the controller's tick: wall time (Step.timings.total) and this thread's CPU time, every tick
            wall, cpu = L.t_total[:n].astype(float) * 1e6, L.cpu[:n].astype(float) * 1e6
            s["tick_us"] = {"p50": round(float(np.median(wall)), 1), "p99": round(float(np.percentile(wall, 99)), 1),
                            "max": round(float(wall.max()), 1)}
            s["tick_cpu_us"] = {"p50": round(float(np.median(cpu)), 1),
                                "p99": round(float(np.percentile(cpu, 99)), 1), "max": round(float(cpu.max()), 1)}
            s["ticks_over_period"] = int((L.t_total[:n] > dt).sum())
        if self._missed is not None:
            s["realtime"] = True
            s["missed_periods"] = int(self._missed)
            s["wall_s"] = round(time.monotonic() - self._wall0, 3)
        if L.phase_acc:
            s["phases"] = [self._phase_summary(ph, acc, L) for ph, acc in L.phase_acc]
        me = self.scenario.model_errors if self.scenario is not None else None
        if me is not None and me.outside_polytopes:
            from lexstack.compiler.resolve import errors_outside_polytopes
            from lexstack.runtime.loading import load_any_spec
            s["outside_guarantee"] = bool(errors_outside_polytopes(load_any_spec(self.compiled.spec_text), self.robot,
                                                                   me.mass, me.com))
        if c.mode == "torque" and self.world.sole_geoms.size:
            s["sole_slip_mm"] = round(watch.max_slip * 1000, 3)
            s["slipped"] = bool(watch.max_slip > SLIP_M)
        if c.mode == "torque":
            s["fell"] = bool(watch.fell)
            s["fall_time_s"] = watch.fall_time
            s["fall_reason"] = watch.fall_reason
            if reach is not None and n:
                tt, err = _task_metrics(L.t[:n], L.reach_pos[:n], refs.targets[reach[1]][0])
                s["task_time_s"] = tt
                s["task_error_mm"] = err
        return s

    def _phase_summary(self, ph, acc: dict, L) -> dict:
        out = {"name": ph.name, "ticks": acc["ticks"], "relaxed_ticks": acc["relaxed"],
               "fallback_ticks": acc["fallback"]}
        for key, value in acc["viol"].items():
            if L.rate[key].shape[1] and acc["ticks"]:
                out[f"{key}_max_violation_{self._monitor_units[key]}"] = value
        return out

    @property
    def _monitor_units(self) -> dict[str, str]:
        return {t.monitor: t.monitor_unit for lv in self.compiled.levels for t in lv.tasks if t.monitor is not None}

    def _phases(self) -> tuple:
        return self.scenario.phases if self.scenario is not None else ()


#: a sole that slid farther than this on the floor (before any fall) counts as a slip [m]
SLIP_M = 0.005
#: a monitored row counts as violated on a tick beyond this (row units: m/s for dampers, m for
#: capture points); the HQP's own tolerance for a relaxed level is 1e-10 on squared slacks
VIOLATED_TOL = 1e-6


def watched_gauges(compiled) -> dict[str, tuple[str, str, np.ndarray, np.ndarray]]:
    """Per MONITOR key whose tasks all declare a GAUGE: (name, unit, scale, offset) with one scale and
    offset per watched row, in :func:`watched_rows`' order (value = scale · ub + offset)."""
    out: dict[str, tuple] = {}
    for key in watched_rows(compiled):
        tasks = [t for lv in compiled.levels for t in lv.tasks if t.monitor == key and t.monitor_rows]
        if not tasks or any(t.gauge is None for t in tasks) or len({t.gauge[:2] for t in tasks}) != 1:
            continue
        scale = np.concatenate([np.full(len(t.monitor_rows), t.gauge[2]) for t in tasks])
        offset = np.concatenate([np.full(len(t.monitor_rows), t.gauge[3]) for t in tasks])
        out[key] = (tasks[0].gauge[0], tasks[0].gauge[1], scale, offset)
    return out


def watched_rows(compiled) -> dict[str, list[tuple[int, np.ndarray]]]:
    """Per MONITOR key: (level index, row indices in that level) of the rows the runtime watches."""
    out: dict[str, list] = {}
    for li, lv in enumerate(compiled.levels):
        for t in lv.tasks:
            if t.monitor is not None and t.monitor_rows:
                out.setdefault(t.monitor, []).append((li, t.start + np.asarray(t.monitor_rows, dtype=int)))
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


class _Watch:
    """What the simulation observes after each physics step: contacts with obstacles, true
    clearance, the hand's position, balance traces, and falls."""

    def __init__(self, sim: Simulation, reach):
        self.sim = sim
        self.reach = reach
        self.contact_ticks = 0
        self.min_clearance = np.inf
        self.fell, self.fall_time, self.fall_reason = False, None, None
        self._corners0: np.ndarray | None = None
        #: the largest horizontal slip of a sole so far [m] (until a fall; see :meth:`_sole_slip`)
        self.max_slip = 0.0

    def _sole_slip(self) -> float:
        """How far the soles have slid on the floor since the first tick [m], world xy: per sole the
        smallest displacement of its four bottom corners (a sole that pivots about an edge keeps
        that edge in place and has not slid), a point contact's ball that of its centre; the largest
        over the soles."""
        w = self.sim.world
        g = w.sole_geoms
        size = w.model.geom_size[g].copy()                                               # (S, 3) half sizes
        size[w.model.geom_type[g] != int(mujoco.mjtGeom.mjGEOM_BOX)] = 0.0              # a ball: its centre
        signs = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=float)
        local = np.concatenate([signs[None] * size[:, None, :2], np.broadcast_to(-size[:, None, 2:3], (len(g), 4, 1))],
                               axis=2)                                                   # (S, 4, 3), geom frame
        R = w.data.geom_xmat[g].reshape(-1, 3, 3)
        corners = (np.einsum("sij,skj->ski", R, local) + w.data.geom_xpos[g][:, None, :])[..., :2]
        if self._corners0 is None:
            self._corners0 = corners
        return float(np.linalg.norm(corners - self._corners0, axis=2).min(axis=1).max())

    def after_physics(self, L: "_Log", k: int, t: float, q: np.ndarray, v: np.ndarray) -> bool:
        """Log tick k's observations; True when the run should stop (a fall, if so configured)."""
        sim, w = self.sim, self.sim.world
        ncon = w.robot_obstacle_contacts()
        i = L.slot(k)
        L.contacts[i] = ncon
        self.contact_ticks += ncon > 0
        if sim.options.clearance and w.obstacle_geoms.size:
            cl = w.clearance(CLEARANCE_CUTOFF)
            L.clearance[i] = cl
            self.min_clearance = min(self.min_clearance, cl)
        if self.reach is not None:
            L.reach_pos[i] = sim._frame_position(self.reach[0])
        if not w.floating:
            return False
        L.base[i] = q[:7]
        if sim.options.detailed_log:
            sim._log_balance(L, k, q, v)
        if not sim.torque:
            return False
        if not self.fell and w.sole_geoms.size:
            self.max_slip = max(self.max_slip, self._sole_slip())
        why = sim._fallen()
        if why is not None and not self.fell:
            self.fell, self.fall_time, self.fall_reason = True, t + sim.compiled.dt, why
            return sim.options.stop_on_fall
        return False


class _Log:
    """The per-tick log of a run, and what the summary needs of every tick.

    The arrays hold the whole run, or with ``keep`` the last ``keep`` ticks in a ring (a long run then
    stays in bounded memory); whatever the arrays keep, the summary's figures cover every tick: the
    smallest readings, the largest monitored-row violations and the phases are accumulated as the
    ticks come, and the timings and statuses of every tick are kept (13 bytes a tick)."""

    #: the per-tick arrays the ring keeps (and a stream appends), besides the readings and monitored rows
    RING = ("t", "q", "base", "q_ref", "cmd", "contacts", "clearance", "reach_pos", "com_est", "com_true", "cp_est",
            "cp_true", "t_pack", "qp_solves", "true_min")
    #: the per-tick arrays of every tick of the run, whatever the ring keeps
    EVERY_TICK = ("status", "t_eval", "t_solve", "t_total", "cpu")

    def __init__(self, ticks: int, n: int, groups: dict[str, int], monitored_rows: dict[str, int],
                 keep: int | None = None, phases=(), stream: str | None = None, gauges: dict | None = None):
        cap = ticks if keep is None else max(1, min(ticks, int(keep)))
        self.capacity = cap
        self._stream = Path(stream) if stream is not None else None
        self._flushed = 0                   # ticks appended to the stream so far
        self.t = np.zeros(cap)
        self.q = np.zeros((cap, n))
        #: a floating base's pose (x, y, z [m], quaternion x y z w), NaN for a fixed base
        self.base = np.full((cap, 7), np.nan)
        self.q_ref = np.full((cap, n), np.nan)
        self.cmd = np.zeros((cap, n))
        self.dist = {g: np.full((cap, m), -1.0) for g, m in groups.items()}
        #: per MONITOR key of the task families: the rows' rates A x and bounds ub
        self.rate = {key: np.zeros((cap, m)) for key, m in monitored_rows.items()}
        self.bound = {key: np.zeros((cap, m)) for key, m in monitored_rows.items()}
        self.contacts = np.zeros(cap, dtype=np.int32)
        self.clearance = np.full(cap, np.nan)
        self.reach_pos = np.full((cap, 3), np.nan)
        self.com_est = np.full((cap, 2), np.nan)
        self.com_true = np.full((cap, 2), np.nan)
        self.cp_est = np.full((cap, 2), np.nan)
        self.cp_true = np.full((cap, 2), np.nan)
        self.t_pack = np.zeros(cap)
        self.qp_solves = np.zeros(cap, dtype=np.int16)
        #: the smallest true skin distance of the tick [m] (before the cells' effects), and of the run
        self.true_min = np.full(cap, np.nan)
        self.true_min_run = np.inf
        # every tick of the run, whatever the ring keeps
        self.status = np.zeros(ticks, dtype=np.int8)
        self.t_eval = np.zeros(ticks, dtype=np.float32)
        self.t_solve = np.zeros(ticks, dtype=np.float32)
        self.t_total = np.zeros(ticks, dtype=np.float32)
        self.cpu = np.zeros(ticks, dtype=np.float32)          # the step's CPU time (this thread) [s]
        self.dist_min = {g: np.inf for g in groups}            # smallest valid reading per sensor [m]
        self.viol_max = {key: 0.0 for key in monitored_rows}    # largest A x − ub per MONITOR key
        #: per MONITOR key with a gauge: (name, unit, scale, offset) (see watched_gauges), its smallest value
        self.gauges = dict(gauges or {})
        self.gauge_min = {key: np.inf for key in self.gauges}
        self.violated = {key: 0 for key in monitored_rows}      # ticks with A x − ub > VIOLATED_TOL
        self.phase_acc = [(ph, {"ticks": 0, "relaxed": 0, "fallback": 0, "viol": dict.fromkeys(monitored_rows, 0.0)})
                          for ph in phases]
        self.last_q = np.zeros(n)
        self.n = 0

    def slot(self, k: int) -> int:
        """Where tick k's entries go in the kept arrays."""
        return k % self.capacity

    def record(self, k: int, t: float, q_joints: np.ndarray, step: Step, raw: dict, q_ref, monitored,
               true_min: float | None = None) -> None:
        """One tick's entries: state, command, status, readings (and the smallest true distance),
        monitored rows, timings."""
        i = k % self.capacity
        if i == 0 and k and self._stream is not None:
            self._flush(k)                  # the ring is full: its ticks go to the stream before slot 0 is reused
        if true_min is not None:
            self.true_min[i] = true_min
            self.true_min_run = min(self.true_min_run, true_min)
        self.t[i] = t
        self.q[i] = q_joints
        self.last_q = q_joints
        self.cmd[i] = step.command
        self.q_ref[i] = q_ref if q_ref is not None else np.nan
        for g, d in raw.items():
            self.dist[g][i] = d
            if d.size:
                valid = d[(d >= 0) & np.isfinite(d)]
                if valid.size:
                    self.dist_min[g] = min(self.dist_min[g], float(valid.min()))
        viol = {}
        if step.x is not None:
            for key, rows in monitored.items():
                rate, bound = [], []
                for li, idx in rows:
                    r = step.levels[li]
                    rate.append(r.A[idx] @ step.x)
                    bound.append(r.ub[idx])
                self.rate[key][i] = rate = np.concatenate(rate)
                self.bound[key][i] = bound = np.concatenate(bound)
                gauge = self.gauges.get(key)
                if gauge is not None and bound.size:
                    finite = np.isfinite(bound)
                    if finite.any():
                        value = gauge[2][finite] * bound[finite] + gauge[3][finite]
                        self.gauge_min[key] = min(self.gauge_min[key], float(value.min()))
                if rate.size:
                    viol[key] = max(0.0, float((rate - bound).max()))
                    self.viol_max[key] = max(self.viol_max[key], viol[key])
                    self.violated[key] += viol[key] > VIOLATED_TOL
        code = STATUS_CODES[step.status]
        self.status[k] = code
        for ph, acc in self.phase_acc:
            if ph.start <= t < ph.end:
                acc["ticks"] += 1
                acc["relaxed"] += code == STATUS_RELAXED
                acc["fallback"] += code == STATUS_FALLBACK
                for key, value in viol.items():
                    acc["viol"][key] = max(acc["viol"][key], value)
        tm = step.timings
        self.t_pack[i] = tm.pack
        self.t_eval[k] = tm.pack + tm.evaluate
        self.t_solve[k] = tm.solve
        self.t_total[k] = tm.total
        self.qp_solves[i] = step.qp_solves
        self.n = k + 1

    def _ring(self) -> dict[str, np.ndarray]:
        out = {name: getattr(self, name) for name in self.RING}
        out.update({f"dist_{g}": a for g, a in self.dist.items()})
        for key in self.rate:
            out[f"{key}_rate"], out[f"{key}_bound"] = self.rate[key], self.bound[key]
        for key, (name, unit, scale, offset) in self.gauges.items():
            # per tick and row the gauge's value; NaN where the row's bound is infinite
            bound = np.asarray(self.bound[key], dtype=float)
            with np.errstate(invalid="ignore"):
                out[f"{name}_{unit}"] = np.where(np.isfinite(bound), scale * bound + offset, np.nan)
        return out

    def _flush(self, upto: int) -> None:
        """Append ticks [flushed, upto) — ring slots 0 … upto − flushed − 1 — to the stream's files."""
        m = upto - self._flushed
        for name, a in self._ring().items():
            with open(self._stream / f"{name}.bin", "ab") as f:
                np.ascontiguousarray(a[:m]).tofile(f)
        self._flushed = upto

    def trim(self, n: int) -> None:
        """Keep the first n ticks (the run ended there): a ring in time order, a stream read back from its
        files as memory maps."""
        if self._stream is not None:
            self._flush(n)
        for name, a in self._ring().items():
            self._put(name, self._kept(name, a, n))
        for name in self.EVERY_TICK:
            setattr(self, name, getattr(self, name)[:n])
        if self._stream is not None:
            self.capacity = max(n, 1)
        self.n = n

    def _kept(self, name: str, a: np.ndarray, n: int) -> np.ndarray:
        """Ticks 0 … n − 1 of one ring array (its last ``capacity`` of them when it wrapped)."""
        if self._stream is not None:
            return (np.memmap(self._stream / f"{name}.bin", dtype=a.dtype, mode="r", shape=(n,) + a.shape[1:])
                    if n else np.zeros((0,) + a.shape[1:], dtype=a.dtype))
        if n <= self.capacity:
            return a[:n]
        return np.roll(a, -(n % self.capacity), axis=0)       # the oldest kept tick sits at slot n % capacity

    def _put(self, name: str, a: np.ndarray) -> None:
        if name.startswith("dist_"):
            self.dist[name[5:]] = a
        elif name.endswith("_rate"):
            self.rate[name[:-5]] = a
        elif name.endswith("_bound"):
            self.bound[name[:-6]] = a
        else:
            setattr(self, name, a)

    def as_dict(self) -> dict:
        """The kept ticks' arrays (the timings and statuses of every tick)."""
        out = {k: v for k, v in vars(self).items() if isinstance(v, np.ndarray) and k != "last_q"}
        if len(self.t) < len(self.status):            # a ring: its per-tick series are the last ticks'
            m = len(self.t)
            for k in self.EVERY_TICK:
                out[k] = out[k][-m:]
        for g, a in self.dist.items():
            out[f"dist_{g}"] = a
        for key in self.rate:
            out[f"{key}_rate"], out[f"{key}_bound"] = self.rate[key], self.bound[key]
        for key, (name, unit, scale, offset) in self.gauges.items():
            # per tick and row the gauge's value; NaN where the row's bound is infinite
            bound = np.asarray(self.bound[key], dtype=float)
            with np.errstate(invalid="ignore"):
                out[f"{name}_{unit}"] = np.where(np.isfinite(bound), scale * bound + offset, np.nan)
        return out


class _Pacer:
    """Paces a loop to the wall clock: one tick per ``period`` [s]. A tick whose work ends after its
    period is missed (counted); the next period then starts from that moment."""

    def __init__(self, period: float):
        self.period = period
        self.missed = 0
        self._deadline = time.monotonic() + period

    def wait(self) -> None:
        now = time.monotonic()
        if now > self._deadline:
            self.missed += 1
            self._deadline = now + self.period
            return
        time.sleep(self._deadline - now)
        self._deadline += self.period
