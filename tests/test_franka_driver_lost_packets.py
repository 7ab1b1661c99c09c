"""The Franka driver's torque mode when the robot loses a packet: a robot that, as the FCI does,
reuses the last torque it received for a cycle whose command never arrived and differences every
command against the torque it applied last (``tau_J_d``), refusing more than 1,000 Nm/s. The robot
here is a stand-in for pylibfranka (no network, no physics: the arm stays where it is, so the posture
task keeps the torque rate saturated at the stack's 900 Nm/s), which is what makes one lost packet
matter: continued from the command the driver sent, the next command is 2 × 0.9 N m from the applied
one, a reflex."""
from __future__ import annotations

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


class _Reflex(RuntimeError):
    """What pylibfranka raises for a reflex (its exceptions derive from RuntimeError)."""


class _TorqueMotion:
    """A torque motion on an arm at rest that loses the commands of the cycles in ``lost``."""

    def __init__(self, lost: set[int]):
        self.lost = lost
        self.cycle = 0
        self.applied = np.zeros(7)
        self.received: list[tuple[int, np.ndarray]] = []

    def readOnce(self):
        state = types.SimpleNamespace(q=list(Q_START), dq=[0.0] * 7, tau_J_d=self.applied.tolist(),
                                      dq_d=[0.0] * 7, ddq_d=[0.0] * 7)
        period = types.SimpleNamespace(to_sec=lambda: PERIOD)
        return state, period

    def writeOnce(self, command):
        self.cycle += 1
        if self.cycle in self.lost:
            return                                  # the robot reuses self.applied
        if command.motion_finished:
            return                                  # the motion ends: the robot's own gravity compensation
        tau = np.asarray(command.tau, dtype=float)
        self.received.append((self.cycle, tau))
        rate = np.abs(tau - self.applied).max() / PERIOD
        if rate > MAX_TORQUE_RATE:
            raise _Reflex(f'motion aborted by reflex! ["controller_torque_discontinuity"] ({rate:.0f} Nm/s)')
        self.applied = tau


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
            return types.SimpleNamespace(last_motion_errors="[]")

    return types.SimpleNamespace(Robot=Robot, Torques=Torques,
                                 RealtimeConfig=types.SimpleNamespace(kIgnore=0, kEnforce=1))


@pytest.mark.parametrize("lost", [{3}, {3, 4}, {5, 40, 41, 90}], ids=["one", "two in a row", "scattered"])
def test_a_lost_packet_does_not_make_the_next_torque_command_a_reflex(monkeypatch, lost):
    """Every command the robot receives is within 1,000 Nm/s of the torque it applied last, across lost
    packets, while the rate is saturated (the robot applied at least 0.85 N m more each received cycle
    on some joint, or the test would not be testing the saturated case)."""
    motion = _TorqueMotion(lost)
    monkeypatch.setattr(franka_driver, "_pylibfranka", lambda: _fake_pylibfranka(motion))
    with lexstack.load(str(SPECS / "fr3_torque.stack")) as controller:
        result = FrankaDriver(controller, "127.0.0.1").run(0.1)
    assert result.error is None, result.error
    steps = [np.abs(b - a).max() for (_, a), (_, b) in zip(motion.received[1:6], motion.received[2:7])]
    assert min(steps) > 0.85, steps
