"""A Franka arm (FR3 or Panda) through libfranka's Python bindings (pylibfranka), at its 1 kHz.

The robot runs the loop: every millisecond libfranka hands over the robot's state
(``readOnce``) and expects the next command (``writeOnce``) before the next cycle; a command that
comes late is a lost cycle for the robot, several in a row a ``communication_constraints_violation``
reflex. The driver ticks the controller once per state, on the robot's clock: the references'
time is the robot's own time (the sum of the cycles libfranka reports), so a cycle the client
missed advances the references by two periods, never by the wall clock. The first cycle holds
the velocity the robot was commanded last (``dq_d``; the robot differences every command against
it), and the controller starts from it.

Velocity specs run in joint velocity mode (``ControllerMode.JointImpedance``): the command is the
controller's joint velocities as they are. Torque specs run in torque mode: the robot adds its own
gravity compensation, so the command is the controller's τ minus the gravity torques of the
controller's model; libfranka rejects a torque command that changes faster than 1,000 Nm/s
(``controller_torque_discontinuity``), which a stack for the robot keeps with
``torque_rate_limits`` (specs/fr3_torque.stack); the rows continue from the torque the robot
reports it applied last (``tau_J_d``, which it reuses after a lost packet), not from the command
sent. libfranka rejects a joint velocity command whose
acceleration or jerk exceeds the arm's limits (``joint_motion_generator_*_discontinuity``
reflexes); the driver adds no filter: a stack meant for the robot keeps its commands within
those limits itself (``acceleration_limits`` and ``jerk_limits``, e.g. specs/fr3_velocity.stack),
and the controller's fallback then brakes within them too.

At the end of the run (``duration``) the driver stops. Velocity mode: the command goes to zero at
the stack's acceleration and jerk limits (:func:`lexstack.runtime.controller.braking_command`, the
fallback's braking), and the motion is finished with a zero command. Torque mode: every joint
reference holds the configuration at that moment and the hierarchy brings the arm to rest (its
joints slower than ``AT_REST``), then the motion is finished with a zero torque command (the
robot's gravity compensation alone). Any libfranka exception (a reflex, a
network fault) ends the run: the driver reports the reflex names and the robot's errors, and
leaves the robot stopped; ``automatic_error_recovery`` is the user's call.
"""
from __future__ import annotations

import dataclasses
import gc
import math
import time
from urllib.parse import urlparse

import numpy as np

from lexstack.dsl.errors import LexstackError
from lexstack.runtime.controller import Controller, RobotState, braking_command

#: the period of libfranka's control loop [s]
PERIOD = 0.001
#: a spec's dt must be the period to this tolerance [s]
PERIOD_TOL = 1e-9
#: a commanded joint velocity below this counts as stopped at the end of a run [rad/s]
STOPPED = 1e-9
#: the longest stop the driver waits for before it finishes the motion anyway [s]
STOP_WITHIN = 2.0
#: torque mode: joints slower than this are at rest, and the motion is finished [rad/s]
AT_REST = 0.01
#: controller steps run at the robot's state before the motion starts (FrankaDriver._warm_up)
WARM_UP_STEPS = 3
#: a fall of the robot's control_command_success_rate by more than this is a lost command (the
#: rate travels as float32; one command in its window of 100 moves it by 0.01)
SUCCESS_RATE_TOL = 1e-6


class DriverError(LexstackError):
    """A robot that cannot be driven with this spec, or a run the robot ended (reflex, network)."""


#: the most a torque command may change from one 1 ms cycle to the next [N m]: the FCI's limit of
#: 1,000 Nm/s, less 1 % for the float32 the command travels in
TORQUE_RATE_STEP = 0.99


def _velocity_rates(commands: np.ndarray, applied: list[tuple[np.ndarray, np.ndarray]]) -> tuple[float, float]:
    """(the largest command rate [rad/s²], the largest jerk [rad/s³]) of velocity commands (k×n), each
    against what the robot differenced it with: the command it applied last and that one's rate (per
    command (dq_d, ddq_d)). After a missed cycle that is the robot's own extrapolation, not the
    command sent before, whose difference would span two cycles."""
    k = min(len(commands), len(applied))    # a run cut off between a state and its command has one more state
    if not k:
        return 0.0, 0.0
    dq_d = np.array([a for a, _ in applied[:k]])
    ddq_d = np.array([r for _, r in applied[:k]])
    rate = (commands[:k] - dq_d) / PERIOD
    jerk = (rate - ddq_d) / PERIOD
    return round(float(np.abs(rate).max()), 4), round(float(np.abs(jerk).max()), 2)


def within_rate(command: np.ndarray, references: list[np.ndarray], step: float) -> tuple[np.ndarray, bool]:
    """``command`` [N m] (7,) clamped per joint to within ``step`` of every torque in ``references``
    (each (7,), every two within 2 ``step`` of each other, so the interval is never empty), and whether
    it was.

    The rate rows keep the command within the spec's rate of the torque the robot reported it applied
    (tau_J_d). After cycles the robot ran without our command in time (missed or late cycles) it may
    difference the next command against the torque it reports, or against any command we sent since
    the last cycle that was in time, or the one before it (commands applied late and not taken into
    its history: what a starved host makes franka-sim do), and a command within the rate of one can
    be twice it from another."""
    lo = np.max(references, axis=0) - step
    hi = np.min(references, axis=0) + step
    if np.all(command >= lo) and np.all(command <= hi):
        return command, False
    return np.clip(command, lo, np.maximum(lo, hi)), True


@dataclasses.dataclass
class DriveResult:
    """What a run on the robot did (:meth:`FrankaDriver.run`)."""

    #: cycles the controller ticked (one per state the robot sent)
    ticks: int = 0
    #: the robot's own time over the run [s] (libfranka's cycle durations summed)
    robot_time_s: float = 0.0
    #: the client's wall time over the run [s]
    wall_s: float = 0.0
    #: cycles the robot ran without a fresh command from us (a reported duration above one period)
    missed_cycles: int = 0
    #: the controller's step [µs], wall and this thread's CPU time: p50, p99, p99.9, max over every tick
    tick_us: dict = dataclasses.field(default_factory=dict)
    tick_cpu_us: dict = dataclasses.field(default_factory=dict)
    #: the read-to-write time of a cycle, the driver's own work included [µs]: p50, p99, p99.9, max
    cycle_us: dict = dataclasses.field(default_factory=dict)
    #: cycles whose read-to-write time exceeded the period (the command cannot have been in time)
    late_cycles: int = 0
    #: commands the robot says did not arrive in time: its ``control_command_success_rate`` (the share
    #: of recent commands received in time) fell from one state to the next
    lost_commands: int = 0
    #: whether automatic error recovery was asked for after an error, and its outcome
    recovered: bool | None = None
    #: ticks per status (ok, relaxed, fallback, failed), and the stop's ticks
    statuses: dict = dataclasses.field(default_factory=dict)
    stop_ticks: int = 0
    #: the largest |q − goal| over joints at the end [rad] (None without a joint goal)
    final_joint_error_rad: float | None = None
    #: per tick the largest |q − q_ref(t)| over joints of the spec's joint reference (the first one
    #: other than the initial posture), p50 / p99 / max over the run [rad]; {} without one
    tracking_error_rad: dict = dataclasses.field(default_factory=dict)
    #: the command's largest change per second over the run (what libfranka checks): velocity mode,
    #: each command against the one the robot applied last (dq_d: its own extrapolation after a
    #: missed cycle) [rad/s²]; torque mode, from the commands' differences [Nm/s]
    max_command_rate: float = 0.0
    #: velocity mode: the command's largest jerk, against the applied command's rate (ddq_d) [rad/s³]
    #: (0 in torque mode)
    max_command_jerk: float = 0.0
    #: torque mode: cycles on which the command was clamped to within the robot's torque rate of the
    #: torques it may difference it against (:func:`within_rate`)
    rate_clamps: int = 0
    #: None, or the libfranka exception that ended the run and the robot's errors then
    error: str | None = None

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def parse_robot_url(url: str) -> str:
    """The host of ``franka://HOST``; :class:`DriverError` for anything else."""
    parsed = urlparse(url)
    if parsed.scheme != "franka" or not parsed.hostname:
        raise DriverError(f"robot '{url}': expected franka://HOST (the robot's or the simulator's address, "
                          f"e.g. franka://172.16.0.2 or franka://127.0.0.1)")
    if parsed.port is not None:
        raise DriverError(f"robot '{url}': libfranka always connects to port 1337; give the host alone")
    return parsed.hostname


def _pylibfranka():
    try:
        import pylibfranka
    except ImportError:
        raise DriverError("the Franka driver needs libfranka's Python bindings: pip install 'lexstack[franka]' "
                          "(pylibfranka)") from None
    return pylibfranka


def _stats(a) -> dict:
    a = np.asarray(a, dtype=float) * 1e6
    if not a.size:
        return {}
    return {"p50": round(float(np.median(a)), 1), "p99": round(float(np.percentile(a, 99)), 1),
            "p99.9": round(float(np.percentile(a, 99.9)), 1), "max": round(float(a.max()), 1)}


class FrankaDriver:
    """Runs ``controller`` on the Franka at ``host`` (see the module docstring).

    ``realtime``: libfranka's realtime check — ``"ignore"`` (any kernel; the default) or
    ``"enforce"`` (refuse to run without a realtime kernel, as on a robot's control PC).
    ``recover``: after a reflex, call libfranka's automatic error recovery (the result says
    whether it succeeded); by default the robot is left in its reflex state for the user."""

    def __init__(self, controller: Controller, host: str, *, realtime: str = "ignore", recover: bool = False):
        c = controller.compiled
        if c.mode not in ("velocity", "torque"):
            raise DriverError(f"spec is in {c.mode} mode: the Franka driver runs velocity and torque specs")
        if controller.robot.floating:
            raise DriverError(f"robot '{controller.robot.name}' has a floating base: a Franka arm is fixed")
        if abs(c.dt - PERIOD) > PERIOD_TOL:
            raise DriverError(f"spec's control period dt is {c.dt * 1000:g} ms; libfranka runs at 1 kHz: "
                              f"write 'control {c.mode}, dt 1 ms'")
        if controller.robot.n_actuated != 7:
            raise DriverError(f"robot '{controller.robot.name}' has {controller.robot.n_actuated} joints; a Franka "
                              f"arm has 7 (use specs/robots/fr3.xml or a Panda model)")
        if realtime not in ("ignore", "enforce"):
            raise DriverError(f"realtime '{realtime}': ignore or enforce")
        self.controller = controller
        self.host = host
        self.realtime = realtime
        self.recover = recover
        self._data = controller.model.createData()

    def _gravity(self, q: np.ndarray) -> np.ndarray:
        """The gravity torques of the controller's model at q [N m] (what the robot adds itself)."""
        import pinocchio as pin
        return pin.computeGeneralizedGravity(self.controller.model, self._data, q)

    def _warm_up(self, robot, torque: bool) -> None:
        """A few controller steps at the robot's present state before the motion starts (their
        commands are not sent): the first step after a load pays for allocations and a cold
        solver (~0.5 ms, several ms on a busy host), which inside the robot's loop made the first
        command late for its cycle. The run's own reset follows at the motion's first state."""
        state = robot.read_once()
        q, v = np.asarray(state.q, dtype=float), np.asarray(state.dq, dtype=float)
        ctl = self.controller
        ctl.reset(RobotState(q, v), last_command=self._gravity(q) if torque else None)
        for k in range(WARM_UP_STEPS):
            ctl.step(RobotState(q, v), time_s=k * PERIOD)

    @staticmethod
    def _at_rest(v: np.ndarray, stopping: int) -> bool:
        """Torque mode's end: the joints slower than AT_REST, or the stop took STOP_WITHIN."""
        return bool(np.abs(v).max() < AT_REST) or stopping * PERIOD > STOP_WITHIN

    def run(self, duration: float) -> DriveResult:
        """Drive for ``duration`` seconds of robot time, then stop (module docstring)."""
        plf = _pylibfranka()
        ctl = self.controller
        limits = ctl.compiled.command_limits
        n = 7
        accel = np.asarray(limits.get("acceleration", [math.inf] * n))
        jerk = np.asarray(limits.get("jerk", [math.inf] * n))
        config = plf.RealtimeConfig.kIgnore if self.realtime == "ignore" else plf.RealtimeConfig.kEnforce
        out = DriveResult()
        try:
            robot = plf.Robot(self.host, config)
        except RuntimeError as exc:                    # pylibfranka's exceptions derive from RuntimeError
            raise DriverError(f"cannot connect to the Franka at {self.host}: {exc}") from None
        ticks = int(round(duration / PERIOD))
        step_s, cpu_s, cycle_s, commands, tracking = [], [], [], [], []
        # velocity mode, per command: what the robot differences it against (dq_d) and that one's rate (ddq_d)
        applied_log: list[tuple[np.ndarray, np.ndarray]] = []
        statuses: dict[str, int] = {}
        wall0 = time.perf_counter()
        robot_t = 0.0
        motion = None
        torque = ctl.compiled.mode == "torque"
        hold: dict = {}
        # everything alive now (the compiled stack, the models) moves out of the collector's reach:
        # a full collection mid-run then walks only what the run itself allocates, not the whole heap
        gc.collect()
        gc.freeze()
        try:
            self._warm_up(robot, torque)
            if torque:
                motion = robot.start_torque_control()
                state, period = motion.readOnce()
                # the robot holds itself against gravity: a zero command continues what it does
                held = np.zeros(n)
                motion.writeOnce(plf.Torques(held.tolist()))
            else:
                motion = robot.start_joint_velocity_control(plf.ControllerMode.JointImpedance)
                state, period = motion.readOnce()
                # the motion starts from the velocity the robot was commanded last (dq_d), held for one
                # cycle: the robot differences every command against it, with no acceleration before it
                held = np.asarray(state.dq_d, dtype=float)
                motion.writeOnce(plf.JointVelocities(held.tolist()))
            commands.append(held)
            state, period = motion.readOnce()
            t0 = time.perf_counter()                # the first cycle's time includes the reset
            rate_before = float(state.control_command_success_rate)
            q0 = np.asarray(state.q)
            applied = self._gravity(q0) + held if torque else held
            ctl.reset(RobotState(q0, np.asarray(state.dq)), last_command=applied)
            last, before = held, held.copy()
            unsure: list[np.ndarray] = []           # torque mode: see within_rate
            stopping = 0
            while True:
                dt_robot = period.to_sec()
                robot_t += dt_robot
                missed = max(0, int(round(dt_robot / PERIOD)) - 1)
                out.missed_cycles += missed
                # the robot's share of commands received in time falls only when one was not: the
                # last command came too late for its cycle even when this client wrote it in time
                # by its own clock (the state it answered reached it late)
                rate_now = float(state.control_command_success_rate)
                lost = rate_now < rate_before - SUCCESS_RATE_TOL
                rate_before = rate_now
                out.lost_commands += lost
                suspect = bool(missed) or lost or (bool(cycle_s) and cycle_s[-1] > PERIOD)
                q, v = np.asarray(state.q), np.asarray(state.dq)
                if not torque:
                    # the robot differences every command against the one it applied last (dq_d, with
                    # its rate ddq_d), which is its own extrapolation after a missed cycle
                    applied = np.asarray(state.dq_d, dtype=float)
                    applied_rate = np.asarray(state.ddq_d, dtype=float)
                    last, before = applied, applied - applied_rate * PERIOD
                    applied_log.append((applied, applied_rate))
                    ctl.follow_commands(last, before)
                else:
                    # the robot differences every torque command against the last one it applied (tau_J_d,
                    # without gravity), which it reuses after a lost packet: the rate rows continue from
                    # that, with the gravity torques at this q that the command will leave out again
                    gravity = self._gravity(q)
                    applied_before, applied = applied, np.asarray(state.tau_J_d, dtype=float) + gravity
                    ctl.follow_commands(applied, applied_before)
                if out.ticks < ticks or (torque and not self._at_rest(v, stopping)):
                    if out.ticks == ticks:
                        # torque mode stops through the hierarchy: every joint reference holds where
                        # the arm is when the run's time is up, at rest
                        hold = {name: (q.copy(), np.zeros(n)) for name in ctl.references.joint_refs(robot_t)}
                    stopping += out.ticks >= ticks
                    s0, c0 = time.perf_counter(), time.thread_time()
                    step = ctl.step(RobotState(q, v), references=hold if out.ticks >= ticks else None,
                                    time_s=robot_t - PERIOD)      # 0 at the first tick
                    step_s.append(time.perf_counter() - s0)
                    cpu_s.append(time.thread_time() - c0)
                    if out.ticks < ticks:
                        refs = ctl.references.joint_refs(robot_t - PERIOD)
                        tracked = next((r for name, r in refs.items() if name != "initial"), None)
                        if tracked is not None:
                            tracking.append(float(np.abs(q - tracked[0]).max()))
                    statuses[step.status.value] = statuses.get(step.status.value, 0) + 1
                    command = np.asarray(step.command, dtype=float)
                    if torque:
                        command = command - gravity      # the robot adds its own gravity torques (at this q)
                        # after missed or late cycles the robot may difference this command against any
                        # command sent since the last cycle that was in time, or the one it last took
                        if suspect:
                            unsure = (unsure or [before]) + [last]
                        else:
                            unsure = []
                        references = [np.asarray(state.tau_J_d, dtype=float), last, *unsure]
                        command, clamped = within_rate(command, references, TORQUE_RATE_STEP)
                        out.rate_clamps += clamped
                    done = False
                elif torque:
                    command, done = np.zeros(n), True
                else:
                    command = braking_command(last, before, accel, jerk, PERIOD)
                    stopping += 1
                    done = bool(np.all(np.abs(command) < STOPPED)) or stopping * PERIOD > STOP_WITHIN
                    if done:
                        command = np.zeros(n)
                cmd = plf.Torques(command.tolist()) if torque else plf.JointVelocities(command.tolist())
                cmd.motion_finished = done
                commands.append(command)
                motion.writeOnce(cmd)
                cycle_s.append(time.perf_counter() - t0)
                out.late_cycles += cycle_s[-1] > PERIOD
                before, last = last, command
                out.ticks += 1
                if done:
                    break
                state, period = motion.readOnce()
                t0 = time.perf_counter()
        except RuntimeError as exc:
            errors = ""
            try:
                errors = str(robot.read_once().last_motion_errors)
            except RuntimeError:
                pass
            out.error = f"{type(exc).__name__}: {exc}" + (f" (robot errors: {errors})" if errors else "")
            if self.recover:
                try:
                    robot.automatic_error_recovery()
                    out.recovered = True
                except RuntimeError:
                    out.recovered = False
        finally:
            out.wall_s = round(time.perf_counter() - wall0, 3)
            gc.unfreeze()
        out.robot_time_s = round(robot_t, 6)
        out.stop_ticks = max(0, out.ticks - ticks)
        out.statuses = statuses
        out.tick_us, out.tick_cpu_us, out.cycle_us = _stats(step_s), _stats(cpu_s), _stats(cycle_s)
        if len(commands) >= 3:
            c = np.asarray(commands)
            if torque:
                rate = np.diff(c, axis=0) / PERIOD
                out.max_command_rate = round(float(np.abs(rate).max()), 4)
            else:
                out.max_command_rate, out.max_command_jerk = _velocity_rates(c[1:1 + len(applied_log)], applied_log)
        if tracking:
            e = np.asarray(tracking)
            out.tracking_error_rad = {"p50": round(float(np.median(e)), 5),
                                      "p99": round(float(np.percentile(e, 99)), 5), "max": round(float(e.max()), 5)}
        goal = ctl.references.goal() if ctl.references is not None else None
        if goal is not None and out.ticks:
            out.final_joint_error_rad = float(np.abs(np.asarray(state.q) - goal).max())
        return out
