"""The Franka driver's torque mode when the robot loses a packet: a robot that, as the FCI does,
reuses the last torque it received for a cycle whose command never arrived and differences every
command against the torque it applied last (``tau_J_d``), refusing more than 1,000 Nm/s. The robot
here is a stand-in for pylibfranka (no network, no physics: the arm stays where it is, so the posture
task keeps the torque rate saturated at the stack's 900 Nm/s), which is what makes one lost packet
matter: continued from the command the driver sent, the next command is 2 × 0.9 N m from the applied
one, a reflex. And a robot that applies a late command and reports it (``tau_J_d``) but does not
record it in the history it differences the next command against (what a starved host makes
franka-sim do): the driver keeps every command within the robot's rate of both."""
from __future__ import annotations

import time
import types

import numpy as np
import pytest

import lexstack
from lexstack.drivers import franka as franka_driver
from lexstack.drivers.franka import FrankaDriver

from conftest import SPECS

Q_START = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
MAX_TORQUE_RATE = 1000.0      # N m / s, the robot's threshold
PERIOD = 1e-3


class _PromptClock:
    """The client's own clock in these runs: every call moves it 50 µs, so no cycle is late by it
    whatever the host's load. A cycle late by the client's clock makes the driver keep the next
    command within the rate of every command the robot may difference it against, a smaller step:
    on a loaded CI host the first step was 0.094 N m instead of the saturated 0.9 (what
    ``test_a_lost_packet...`` checks it is testing), the first cycle's reset and tick having taken
    over 1 ms. These tests are of the robot's lost and late packets; the starved-client test
    (test_franka_driver.py) runs on the real clock."""

    def __init__(self):
        self.now = 0.0

    def perf_counter(self) -> float:
        self.now += 5e-5
        return self.now

    @staticmethod
    def thread_time() -> float:
        return time.thread_time()


class _Reflex(RuntimeError):
    """What pylibfranka raises for a reflex (its exceptions derive from RuntimeError)."""


class _TorqueMotion:
    """A torque motion on an arm at rest that loses the commands of the cycles in ``lost``.

    ``unrecorded``: cycles whose command is applied and reported but not differenced against (it
    came too late for its cycle); ``late_shows`` whether the client sees that as a missed cycle in
    the period it is handed, or only in the robot's share of commands received in time
    (``control_command_success_rate``, here received / cycles, as franka-sim reports it)."""

    def __init__(self, lost: set[int], unrecorded: frozenset[int] = frozenset(), late_shows: bool = True):
        self.lost = lost
        self.unrecorded = unrecorded
        self.late_shows = late_shows
        self.cycle = 0
        self.applied = np.zeros(7)      # what the robot applies and reports (tau_J_d)
        self.judged = np.zeros(7)       # what it differences the next command against
        self.received: list[tuple[int, np.ndarray]] = []
        self.in_time: list[bool] = []   # per cycle, whether its command arrived in time

    def readOnce(self):
        rate = sum(self.in_time[-100:]) / len(self.in_time[-100:]) if self.in_time else 0.0
        state = types.SimpleNamespace(q=list(Q_START), dq=[0.0] * 7, tau_J_d=self.applied.tolist(),
                                      dq_d=[0.0] * 7, ddq_d=[0.0] * 7, control_command_success_rate=rate)
        late = self.cycle in self.unrecorded and self.late_shows
        period = types.SimpleNamespace(to_sec=lambda: 2 * PERIOD if late else PERIOD)
        return state, period

    def writeOnce(self, command):
        self.cycle += 1
        self.in_time.append(self.cycle not in self.lost and self.cycle not in self.unrecorded)
        if self.cycle in self.lost:
            return                                  # the robot reuses self.applied
        if command.motion_finished:
            return                                  # the motion ends: the robot's own gravity compensation
        tau = np.asarray(command.tau, dtype=float)
        self.received.append((self.cycle, tau))
        rate = np.abs(tau - self.judged).max() / PERIOD
        if rate > MAX_TORQUE_RATE:
            raise _Reflex(f'motion aborted by reflex! ["controller_torque_discontinuity"] ({rate:.0f} Nm/s)')
        self.applied = tau
        if self.cycle not in self.unrecorded:
            self.judged = tau


def _fake_pylibfranka(motion: _TorqueMotion):
    class Torques:
        def __init__(self, tau):
            self.tau, self.motion_finished = list(tau), False

    class Robot:
        def __init__(self, host, config):
            pass

        def start_torque_control(self):
            return motion

        def read_once(self):
            return types.SimpleNamespace(q=list(Q_START), dq=[0.0] * 7, last_motion_errors="[]")

    return types.SimpleNamespace(Robot=Robot, Torques=Torques,
                                 RealtimeConfig=types.SimpleNamespace(kIgnore=0, kEnforce=1))


@pytest.mark.parametrize("lost", [{3}, {3, 4}, {5, 40, 41, 90}], ids=["one", "two in a row", "scattered"])
def test_a_lost_packet_does_not_make_the_next_torque_command_a_reflex(monkeypatch, lost):
    """Every command the robot receives is within 1,000 Nm/s of the torque it applied last, across lost
    packets, while the rate is saturated (the robot applied at least 0.85 N m more each received cycle
    on some joint, or the test would not be testing the saturated case)."""
    motion = _TorqueMotion(lost)
    monkeypatch.setattr(franka_driver, "_pylibfranka", lambda: _fake_pylibfranka(motion))
    monkeypatch.setattr(franka_driver, "time", _PromptClock())
    with lexstack.load(str(SPECS / "fr3_torque.stack")) as controller:
        result = FrankaDriver(controller, "127.0.0.1").run(0.1)
    assert result.error is None, result.error
    steps = [np.abs(b - a).max() for (_, a), (_, b) in zip(motion.received[1:6], motion.received[2:7])]
    assert min(steps) > 0.85, steps


@pytest.mark.parametrize("late_shows", [True, False], ids=["as a missed cycle", "in the success rate alone"])
@pytest.mark.parametrize("stale", [frozenset({4}), frozenset({2, 3}), frozenset({6, 30, 31})],
                         ids=["once", "the first two", "twice"])
def test_a_reported_torque_the_robot_does_not_difference_against_is_no_reflex(monkeypatch, stale, late_shows):
    """After a late command the robot reports the last torque it applied but differences the next
    command against the one before: the driver clamps the command to within the robot's rate of
    both (counted), and no reflex — whether the client sees the late command as a missed cycle or
    only as a fall of the robot's success rate (a state that reached the client late: CI once
    ended the torque run on its third tick so, 1,800 Nm/s). Without the clamp the same run is a
    reflex, and so is the run whose late commands show in the success rate alone when the driver
    does not read it (the tests can fail for their reasons)."""
    monkeypatch.setattr(franka_driver, "time", _PromptClock())

    def drive(motion):
        monkeypatch.setattr(franka_driver, "_pylibfranka", lambda: _fake_pylibfranka(motion))
        with lexstack.load(str(SPECS / "fr3_torque.stack")) as controller:
            return FrankaDriver(controller, "127.0.0.1").run(0.1)

    result = drive(_TorqueMotion(set(), stale, late_shows))
    assert result.error is None, result.error
    assert result.rate_clamps >= 1
    assert result.lost_commands == len(stale)
    if not late_shows:
        with monkeypatch.context() as m:
            m.setattr(franka_driver, "SUCCESS_RATE_TOL", np.inf)
            blind = drive(_TorqueMotion(set(), stale, late_shows))
        assert blind.error is not None and "torque_discontinuity" in blind.error
    monkeypatch.setattr(franka_driver, "within_rate", lambda command, references, step: (command, False))
    unclamped = drive(_TorqueMotion(set(), stale, late_shows))
    assert unclamped.error is not None and "torque_discontinuity" in unclamped.error
