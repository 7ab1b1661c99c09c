"""Planning beside the loop (runtime/plan_worker.py, the Replanner's queries): an answer is never used
before its latency has passed, a path that what the skin sensed meanwhile blocks is dropped, the loop
ticks while a query runs, one query at a time, and an abandoned query frees its worker."""
from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from lexstack.runtime.plan_worker import (STATES_PER_SECOND, PlanClock, PlanQuery, PlanWorker, PlanWorkerError,
                                          QueryProgress)
from lexstack.runtime.planning import (CycleReference, LinkHulls, PlannedReference, PlanningOptions, PlanResult,
                                       PlanSettings)
from lexstack.runtime.loading import prepare
from lexstack.runtime.references import JointTrajectorySequencer

from conftest import SPECS

START = np.radians([-45, -20, 40, -110, -90, 0])
GOAL = np.radians([45, -20, 40, -110, -90, 0])
DT = 0.01


class StraightPlanner:
    """A planner that answers the straight way after ``checks`` state checks (reported as it goes); with
    ``hold`` it first waits on that event (thread workers), with ``ignore_cancel`` it does not stop
    when abandoned (it sleeps ``sleep`` seconds instead)."""

    def __init__(self, checks: int = 5000, hold: threading.Event | None = None, sleep: float = 0.0,
                 ignore_cancel: bool = False, linger: float = 0.0):
        self.checks, self.hold, self.sleep, self.ignore_cancel = checks, hold, sleep, ignore_cancel
        self.linger = linger                # seconds between its last check and its answer
        self.calls = 0

    def __call__(self):                    # the worker's factory: the planner is itself
        return self

    def plan(self, start, goal, points, clearance, budget, seed, progress=None):
        self.calls += 1
        if self.hold is not None:
            self.hold.wait(60)
        for k in range(1, self.checks + 1):
            progress.checks = k
            if progress.cancelled and not self.ignore_cancel:
                return PlanResult(None, "abandoned", 0.0, k)
            if self.sleep and not self.ignore_cancel:
                time.sleep(self.sleep / self.checks)
        if self.ignore_cancel:
            time.sleep(self.sleep)
        time.sleep(self.linger)
        return PlanResult(np.array([start, goal]), "ok", 0.0, self.checks)


@pytest.fixture(scope="module")
def arm():
    spec, _, robot, compiled = prepare(SPECS / "ur5_skin_replan.stack", None)
    return robot, compiled


def _reference(arm, factory, clock="modelled", worker="thread", kind="planned", ahead=0.0):
    robot, compiled = arm
    cfg = PlanSettings(clearance=0.04, budget=1.0, seed=3, stall=0.2, ahead=ahead)
    options = PlanningOptions(clock, worker)
    if kind == "cycle":
        ref = CycleReference("trajectory", np.array([START, GOAL]), robot, compiled.cells, DT, speed=0.5,
                             lead=0.05, settings=cfg, options=options)
    else:
        ref = PlannedReference("trajectory", JointTrajectorySequencer(np.array([0.0, 4.0]), np.array([START, GOAL])),
                               GOAL, robot, compiled.cells, DT, settings=cfg, speed=0.5, lead=0.05, options=options)
    rp = ref.replanner
    rp.worker.close()
    rp.worker = PlanWorker(factory, worker)
    return ref


def _tick(ref, arm, t, joints=START, stalled=True):
    robot, compiled = arm
    quiet = {group: np.full(len(cells), np.inf) for group, cells in compiled.cells.items()}
    ref.replanner.settle(t)
    ref.observe(t, robot.configuration(joints), quiet, stalled)     # a damper row held: the stall window runs


def _tick_until_switched(ref, arm, ticks: int = 200) -> int:
    """Tick (the robot at START, a damper row held) until the reference follows a planned path; that tick."""
    for k in range(ticks):
        _tick(ref, arm, k * DT)
        if ref.follower is not None:
            break
    ref.replanner.close()
    return k


@pytest.mark.parametrize("worker", ["thread", "process"])
def test_an_answer_is_never_used_before_its_modelled_latency_has_passed(arm, worker):
    checks = 3456                       # 0.3456 s at STATES_PER_SECOND
    ref = _reference(arm, StraightPlanner(checks), worker=worker)
    rp = ref.replanner
    started, switched = None, None
    for k in range(200):
        t = k * DT
        _tick(ref, arm, t)
        if started is None and rp.busy:
            started = t
        if ref.follower is not None:
            switched = t
            break
    rp.close()
    assert started == pytest.approx(0.2)                                  # the stall window
    latency = checks / STATES_PER_SECOND
    # the first tick at or after the answer's time, never one before
    assert switched == pytest.approx(started + math.ceil(latency / DT - 1e-9) * DT)
    (event,) = rp.events
    assert event.outcome == "applied" and event.latency_s == pytest.approx(latency)
    assert rp.in_flight_s == pytest.approx(switched - started, abs=1e-9)


def test_an_answer_due_on_a_tick_is_used_on_that_tick_however_late_the_worker_sends_it(arm):
    """A latency of a whole number of ticks may exceed the ticks' time by rounding: the clock waits for
    the answer then, rather than decide by when it happens to arrive."""
    started = 20 * DT                                        # the stall window ends on tick 20
    m = next(m for m in range(10, 80) if (20 + m) * DT - started < m * DT)     # elapsed rounds below m ticks
    ref = _reference(arm, StraightPlanner(int(round(m * DT * STATES_PER_SECOND)), linger=0.3))
    assert _tick_until_switched(ref, arm) == 20 + m


def test_a_measured_answer_waits_for_the_wall_time_the_query_took(arm):
    ref = _reference(arm, StraightPlanner(200, sleep=0.25), clock="measured")
    k = _tick_until_switched(ref, arm)
    (event,) = ref.replanner.events
    assert event.latency_s >= 0.25 and event.wall_s >= 0.25
    assert k * DT - event.time >= event.latency_s - 1e-9


def test_the_loop_keeps_ticking_while_a_query_runs_and_one_query_at_a_time(arm):
    hold = threading.Event()
    planner = StraightPlanner(100, hold=hold)
    ref = _reference(arm, planner, clock="arrival")
    rp = ref.replanner
    ticks_in_flight = 0
    for k in range(300):                # the stall monitor fires again and again: no second query starts
        _tick(ref, arm, k * DT)
        ticks_in_flight += rp.busy
    for _ in range(1000):               # the worker thread has taken the query (and waits on `hold`)
        if planner.calls:
            break
        time.sleep(0.01)
    assert rp.busy and ticks_in_flight >= 250 and planner.calls == 1 and rp.events == []
    with pytest.raises(PlanWorkerError, match="at most one"):
        rp.worker.submit(PlanQuery(99, START, GOAL, np.zeros((0, 3)), 0.04, 1.0, 1))
    hold.set()
    while ref.follower is None:
        _tick(ref, arm, (k := k + 1) * DT)
        time.sleep(0.001)
    rp.close()
    (event,) = rp.events
    # arrival: the latency is the controller time from the query's tick (0.2 s) to the tick that used it
    assert event.outcome == "applied" and event.latency_s == pytest.approx(k * DT - 0.2)
    assert event.latency_s >= 2.99 - 0.2


def test_a_path_that_points_sensed_during_the_query_block_is_dropped(arm):
    robot, _ = arm
    ref = _reference(arm, StraightPlanner(3000))
    rp = ref.replanner
    _tick(ref, arm, 0.0)
    _tick(ref, arm, 0.2)
    assert rp.busy
    # while the query runs, the skin sees something on the straight way (half way through the pan)
    hulls = LinkHulls(robot)
    mid = robot.configuration(0.5 * (START + GOAL))
    R, T = hulls._placements(mid)
    on_path = (R[1] @ hulls.hulls[1].centre + T[1])[None, :]
    assert hulls.distance_bound(mid, on_path) < 0.0
    rp.sensed.add(on_path, 0.25)
    for k in range(21, 80):
        _tick(ref, arm, k * DT)
    rp.close()
    (event,) = rp.events
    assert (event.reason, event.outcome) == ("ok", "dropped") and ref.follower is None
    # the same query without that point is applied
    ref = _reference(arm, StraightPlanner(3000))
    for k in range(80):
        _tick(ref, arm, k * DT)
    ref.replanner.close()
    assert [e.outcome for e in ref.replanner.events] == ["applied"] and ref.follower is not None


def test_the_switch_joins_the_path_from_where_the_robot_is_now(arm):
    ref = _reference(arm, StraightPlanner(2000))
    rp = ref.replanner
    _tick(ref, arm, 0.0)
    _tick(ref, arm, 0.2)
    moved = START + np.radians([20, 0, 0, 0, 0, 0])         # the robot went on along the old reference
    for k in range(21, 60):
        _tick(ref, arm, k * DT, joints=moved)
        if ref.follower is not None:
            break
    rp.close()
    P = ref.follower.waypoints
    assert np.allclose(P[0], moved) and np.allclose(P[-1], GOAL)
    # the straight way passes through `moved`: the join is (nearly) empty and the rest goes straight on
    assert np.abs(P[1] - moved).max() < 0.03 and len(P) <= 3


@pytest.mark.parametrize("ignore_cancel", [False, True])
def test_an_abandoned_query_frees_its_worker(arm, ignore_cancel):
    # a query that needs 4.5 budgets of checks passes ABANDON_AFTER x budget x boxes (4 s) on the modelled clock
    slow = StraightPlanner(45_000, sleep=(5.0 if ignore_cancel else 0.0), ignore_cancel=ignore_cancel)
    ref = _reference(arm, slow, worker="process")
    rp = ref.replanner
    k = 0
    while not rp.events:
        _tick(ref, arm, k * DT)
        k += 1
    (event,) = rp.events
    assert event.outcome == "abandoned" and ref.follower is None
    assert rp.worker.free() and rp.worker.restarts == (1 if ignore_cancel else 0)
    # the worker takes the next query (the stall window runs again) and answers it
    deadline = k + 800
    while len(rp.events) < 2 and k < deadline:
        _tick(ref, arm, k * DT)
        k += 1
    rp.close()
    assert [e.outcome for e in rp.events][:1] == ["abandoned"] and len(rp.events) == 2


def test_a_query_for_a_leg_that_ended_is_stale(arm):
    hold = threading.Event()
    ref = _reference(arm, StraightPlanner(100, hold=hold), kind="cycle", clock="arrival")
    rp = ref.replanner
    for k in range(30):
        _tick(ref, arm, k * DT)
    assert rp.busy
    ref.follower.s = ref.follower.length                      # the robot reaches the waypoint
    _tick(ref, arm, 0.3, joints=GOAL, stalled=False)
    hold.set()
    assert [e.outcome for e in rp.events] == ["stale"] and ref.leg == 1
    for _ in range(200):                                       # the cancelled answer drains; the worker is free
        if rp.worker.free():
            break
        time.sleep(0.01)
    rp.close()
    assert rp.worker.free()


def test_the_modelled_clock_counts_state_checks_and_never_waits_past_what_it_must_know():
    class _W:
        progress = QueryProgress.local()
        submitted_wall = time.monotonic()
        in_flight = object()

        def answer(self, timeout=0.0):
            if timeout > 0:                        # waited on: the query goes on checking meanwhile
                time.sleep(timeout)
                self.progress.checks += 100
            return None
    clock, w = PlanClock("modelled"), _W()
    clock.settle(w, 0.05)                           # waits until 0.05 s worth of checks have been made
    assert w.progress.checks > 0.05 * STATES_PER_SECOND
    before = w.progress.checks
    clock.settle(w, 0.01)                           # already known: no wait
    assert w.progress.checks == before
    with pytest.raises(PlanWorkerError, match="unknown planning clock"):
        PlanClock("wall")


def test_a_planning_process_that_dies_loses_its_query_and_is_restarted(arm):
    ref = _reference(arm, StraightPlanner(20_000, sleep=3.0), worker="process", clock="arrival")
    rp = ref.replanner
    k = 0
    while not rp.busy:
        _tick(ref, arm, k * DT)
        k += 1
    rp.worker._proc.kill()                  # the planning process dies mid-query
    rp.worker._proc.wait()
    for _ in range(50):
        _tick(ref, arm, k * DT)             # the tick goes on, and never raises
        k += 1
        if rp.events:
            break
    assert [e.outcome for e in rp.events] == ["worker_failed"] and rp.worker.restarts == 1
    assert rp.worker._proc.poll() is None   # a new process, ready for the next query
    rp.close()


def test_a_controller_with_a_planned_reference_starts_its_worker_at_reset_and_stops_it_on_close():
    import lexstack
    with lexstack.load(str(SPECS / "ur5_skin_replan.stack"), str(SPECS / "scenarios" / "ur5-detour.yaml")) as c:
        assert c.planning == PlanningOptions("arrival", "process")
        state = lexstack.RobotState(np.radians([-45, -20, 40, -110, -90, 0]), np.zeros(6))
        step = c.step(state, {"skin": np.full(8, math.inf)})
        (replanner,) = c.references.replanners.values()
        proc = replanner.worker._proc
        assert step.ok and proc.poll() is None                   # started with the controller, idle
    assert proc.poll() is not None                               # stopped with it (by its PID)


def test_the_loop_checks_a_few_configurations_a_tick_and_finishes_the_check_over_the_next_ticks(arm):
    from lexstack.runtime.planning import LOOKAHEAD_STEP, SCAN_SAMPLES_PER_TICK
    robot, _ = arm
    ref = _reference(arm, StraightPlanner(100), kind="cycle", ahead=math.radians(90), clock="modelled")
    rp = ref.replanner
    hulls = rp.hulls
    far = np.array([[3.0, 3.0, 3.0]])                              # sensed, but nowhere near the path
    rp.sensed.add(far, 0.0)
    calls, per_tick = [0], []
    original = hulls.distance_bound

    def counted(*a, **k):
        calls[0] += 1
        return original(*a, **k)
    hulls.distance_bound = counted
    for k in range(20):
        calls[0] = 0
        _tick(ref, arm, k * DT, stalled=False)
        per_tick.append(calls[0])
    rp.close()
    samples = math.ceil(math.radians(90) / LOOKAHEAD_STEP) + 1    # the whole 90 deg, clear: every sample
    full, rest = divmod(samples, SCAN_SAMPLES_PER_TICK)
    first = [SCAN_SAMPLES_PER_TICK] * full + ([rest] if rest else [])
    assert max(per_tick) <= SCAN_SAMPLES_PER_TICK and per_tick[:len(first)] == first   # one check, spread
    assert rp.events == [] and not rp.busy
