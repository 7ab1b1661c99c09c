"""Reference signals for the compiled stack's parameters: joint trajectories, postures, targets.

A joint trajectory is a list of waypoints joined by straight lines in joint space
with a time parametrization: waypoint k is reached ``duration_k`` after waypoint
k−1 (thesis §2.3.3, the trajectory sequencer). Before the first waypoint and after
the last one the reference holds still.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from lexstack.compiler.robots import RobotModel
from lexstack.compiler.stack import CompiledStack
from lexstack.compiler.stack_records import CycleRecord, PlannedRecord, PostureRecord, TargetRecord, TrajectoryRecord
from lexstack.dsl import scenario as SC
from lexstack.dsl.errors import LexstackError


class ReferenceSetupError(LexstackError, ValueError):
    """A reference cannot be set up for this stack (e.g. a relative target no frame task uses)."""


@dataclass
class JointTrajectorySequencer:
    """Piecewise-linear joint reference q_ref(t) [rad] and its velocity [rad/s]."""

    times: np.ndarray       # (k,) arrival time of each waypoint [s]
    points: np.ndarray      # (k, n) joint values [rad]

    @classmethod
    def from_waypoints(cls, waypoints, robot: RobotModel, start: np.ndarray) -> "JointTrajectorySequencer":
        """From waypoints (``q``: every joint; ``joints``: (name, value) pairs, the others kept from
        the previous waypoint, the first from ``start``)."""
        times, t = [], 0.0
        for w in waypoints:
            t += w.duration
            times.append(t)
        return cls(np.array(times), np.array(waypoint_positions(waypoints, robot, start)))

    def __post_init__(self) -> None:
        still = np.zeros(self.points.shape[1])
        still.setflags(write=False)
        self._start = (self.points[0].copy(), still)
        self._end = (self.points[-1].copy(), still)
        for a in self._start + self._end:
            a.setflags(write=False)
        # per segment k (waypoint k−1 → k): its start time, start point and velocity (read-only)
        T, P = self.times, self.points
        self._times = [float(x) for x in T]
        self._segments = [None] + [
            (self._times[k - 1], P[k - 1].copy(),
             (P[k] - P[k - 1]) / (T[k] - T[k - 1]) if T[k] > T[k - 1] else np.zeros(P.shape[1]))
            for k in range(1, len(T))]
        for seg in self._segments[1:]:
            seg[1].setflags(write=False)
            seg[2].setflags(write=False)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref, v_ref) at time t; before the first and after the last waypoint the same read-only
        arrays every call (the velocity of a segment too)."""
        T = self._times
        if len(T) == 1 or t <= T[0]:
            return self._start
        if t >= T[-1]:
            return self._end
        t0, p0, velocity = self._segments[bisect.bisect_right(T, t)]
        return p0 + (t - t0) * velocity, velocity

    @property
    def goal(self) -> np.ndarray:
        return self.points[-1].copy()

    @property
    def end_time(self) -> float:
        return float(self.times[-1])


def waypoint_positions(waypoints, robot: RobotModel, start: np.ndarray) -> list[np.ndarray]:
    """Every waypoint as all actuated joints' positions [rad or m]."""
    out, previous = [], np.asarray(start, dtype=float)
    for w in waypoints:
        if len(w.q):
            current = np.asarray(w.q, dtype=float)
        else:
            current = previous.copy()
            for name, value in w.joints:
                current[robot.joint_index(name)] = value
        out.append(current)
        previous = current
    return out


def _rpy_matrix(rpy) -> np.ndarray:
    return pin.rpy.rpyToMatrix(*[float(x) for x in rpy])


class References:
    """Every reference and target a compiled stack reads, for a given scenario."""

    def __init__(self, compiled: CompiledStack, robot: RobotModel, scenario: SC.Scenario | None, q0: np.ndarray,
                 planning=None):
        """``planning``: the :class:`~lexstack.runtime.planning.PlanningOptions` of planned references."""
        self.compiled = compiled
        self.trajectories: dict[str, JointTrajectorySequencer] = {}
        #: the cycle and planned references among them (they also watch the tick: :meth:`observe`)
        self.planned: dict = {}
        self.constants: dict[str, np.ndarray] = {}
        self.targets: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._still = None          # cached (q, 0) pairs of the constant references
        initial = robot.joint_positions(q0)
        supplied = {}
        if scenario is not None and scenario.trajectory is not None:
            supplied[scenario.trajectory.reference] = scenario.trajectory.waypoints
        for name, ref in compiled.references.items():
            if isinstance(ref, TrajectoryRecord):
                waypoints = supplied.get(name)
                if waypoints is None:
                    waypoints = [_W(np.asarray(w.q), w.joints, w.duration) for w in ref.waypoints]
                if isinstance(ref, PlannedRecord) and not waypoints and not ref.goal:
                    raise ReferenceSetupError(f"planned reference '{name}' has no goal: give goal [...] or "
                                              f"waypoints (in the spec or the scenario's trajectory)")
                if ref.cycling and len(waypoints) < 2:
                    raise ReferenceSetupError(f"reference '{name}' visits its waypoints in a loop and needs at "
                                              f"least 2, got {len(waypoints)}")
                if not waypoints:
                    waypoints = [_W(initial, (), 0.0)]
                sequencer = JointTrajectorySequencer.from_waypoints(waypoints, robot, initial)
                if isinstance(ref, CycleRecord):
                    sequencer = _follower(name, ref, sequencer, robot, compiled, planning)
                    self.planned[name] = sequencer
                self.trajectories[name] = sequencer
            elif isinstance(ref, PostureRecord):
                if ref.state == "initial":
                    self.constants[name] = initial
                elif ref.state is not None:
                    self.constants[name] = robot.joint_positions(robot.posture(ref.state))
                else:
                    self.constants[name] = np.asarray(ref.q, dtype=float)
        self.constants["initial"] = initial
        # frame targets: the scenario's value overrides the spec's
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q0)
        overrides = {t.name: t for t in (scenario.targets if scenario is not None else ())}
        for name, ref in compiled.references.items():
            if not isinstance(ref, TargetRecord):
                continue
            o = overrides.get(name)
            position = np.asarray(o.position if o is not None else ref.position, dtype=float)
            rpy = o.rpy if o is not None and o.rpy is not None else ref.rpy
            relative = o.relative if o is not None else ref.relative
            frame = self._frame_of(name)
            if relative:
                if frame is None and name in compiled.target_frames():
                    # a com task's: an offset from the centre of mass at start
                    com0 = pin.centerOfMass(robot.model, robot.model.createData(), q0)
                    self.targets[name] = (com0 + position, _rpy_matrix(rpy))
                    continue
                if frame is None:
                    raise ReferenceSetupError(f"relative target '{name}' is not used by any frame or com task: "
                                              f"its offset has no pose to start from")
                M = data.oMf[robot.frame_id(frame)]
                self.targets[name] = (M.translation + position, _rpy_matrix(rpy) @ M.rotation)
            else:
                self.targets[name] = (position, _rpy_matrix(rpy))

    def _frame_of(self, target: str) -> str | None:
        """The frame whose task uses this target (relative targets are offsets from its initial pose)."""
        return self.compiled.target_frames().get(target)

    def joint_refs(self, t: float) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """(q_ref [rad], v_ref [rad/s]) of every joint reference at time t [s] (a dict to read, not
        to change: without trajectories it is the same one every tick)."""
        if self._still is None or self._still[0] is not self.constants:
            self._still = (self.constants, {name: (q, np.zeros_like(q)) for name, q in self.constants.items()})
        if not self.trajectories:
            return self._still[1]
        out = {name: seq(t) for name, seq in self.trajectories.items()}
        out.update(self._still[1])
        return out

    def observe(self, t: float, q: np.ndarray, distances: dict[str, np.ndarray], damper_active: bool) -> None:
        """After a solved tick: the planned references see the state and the readings (and may replan)."""
        for ref in self.planned.values():
            ref.observe(t, q, distances, damper_active)

    @property
    def replanners(self) -> dict:
        """The replanners of the planned references, by reference name."""
        return {name: r.replanner for name, r in self.planned.items() if r.replanner is not None}

    def settle(self, t: float) -> None:
        """Before the tick at t: every planning query's answer is known to be available or not
        (a simulated planning clock may wait for its worker; see plan_worker.PlanClock)."""
        for replanner in self.replanners.values():
            replanner.settle(t)

    def close(self) -> None:
        """Stop every planning worker."""
        for replanner in self.replanners.values():
            replanner.close()

    def goal(self) -> np.ndarray | None:
        """The joint goal for the final joint error: the first trajectory's last waypoint, else the
        first joint posture other than the initial one; None when there is neither."""
        for seq in self.trajectories.values():
            return seq.goal
        for name, q in self.constants.items():
            if name != "initial":
                return q.copy()
        return None


def _follower(name: str, ref: CycleRecord, sequencer: JointTrajectorySequencer, robot: RobotModel,
              compiled: CompiledStack, planning):
    """The runtime object of a cycle or planned reference."""
    from .planning import CycleReference, PlannedReference, PlanSettings
    settings = None
    if isinstance(ref, PlannedRecord):
        settings = PlanSettings(planner=ref.planner, stall=ref.stall, progress=ref.progress,
                                clearance=ref.clearance, budget=ref.budget, seed=ref.seed,
                                memory=ref.memory_s, ahead=ref.ahead)
    if ref.cycling:
        return CycleReference(name, sequencer.points.copy(), robot, compiled.cells, compiled.dt, speed=ref.speed,
                              lead=ref.lead, tolerance=ref.tolerance, settings=settings, options=planning)
    goal = np.asarray(ref.goal, dtype=float) if ref.goal else sequencer.goal
    return PlannedReference(name, sequencer, goal, robot, compiled.cells, compiled.dt, settings=settings,
                            speed=ref.speed, lead=ref.lead, options=planning)


@dataclass
class _W:
    q: np.ndarray
    joints: tuple
    duration: float
