"""The Franka driver against the vendor's own driver stack: pylibfranka (libfranka's Python bindings) in
this process, talking libfranka's network protocol on 127.0.0.1 to franka-sim, a MuJoCo server of the
protocol, in a process and virtualenv of its own (it pins numpy and mujoco). The arm it simulates is the
project's specs/robots/fr3.xml; the robot's motion limits and communication constraints are enforced,
as on the real robot. Run under ``chrt -r 1`` when root; every process is stopped by its PID; the run is
judged by the robot's clock and the client's."""
from __future__ import annotations

import os
import re
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import lexstack
from lexstack.drivers.franka import DriverError, FrankaDriver, parse_robot_url

from conftest import SPECS

HERE = Path(__file__).resolve().parent
FR3_VELOCITY = str(SPECS / "fr3_velocity.stack")
FRANKA_SIM = "franka-sim==1.1.7"
#: where the server's virtualenv is made once (LEXSTACK_FRANKA_SIM_VENV overrides)
VENV = Path(os.environ.get("LEXSTACK_FRANKA_SIM_VENV",
                           Path.home() / ".cache" / "lexstack" / "venv-franka-sim-1.1.7"))
#: the robot's state is float32: the commands, continued from the dq_d it reports, carry its rounding
ROUNDING = 1 + 1e-4
pylibfranka = pytest.importorskip("pylibfranka", reason="the test extras install pylibfranka")


def server_python() -> Path:
    """The server virtualenv's Python, made (python -m venv, pip install franka-sim) when missing."""
    python = VENV / "bin" / "python"
    ok = (python.exists()
          and subprocess.run([str(python), "-c", "import franka_sim"], capture_output=True).returncode == 0)
    if not ok:
        shutil.rmtree(VENV, ignore_errors=True)
        VENV.parent.mkdir(parents=True, exist_ok=True)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        done = subprocess.run([str(python), "-m", "pip", "install", "-q", FRANKA_SIM], capture_output=True, text=True)
        if done.returncode:
            pytest.fail(f"cannot install {FRANKA_SIM} into {VENV}: {done.stderr[-2000:]}")
    return python


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


def _realtime_prefix() -> list[str]:
    return ["chrt", "-r", "1"] if os.geteuid() == 0 and shutil.which("chrt") else []


@pytest.fixture()
def franka_sim():
    """A franka-sim server on 127.0.0.1:1337 for one test; stopped by its PID afterwards."""
    if _port_open(1337):
        pytest.fail("something already listens on 127.0.0.1:1337 (libfranka's port)")
    python = server_python()
    env = dict(os.environ, FR3_MJCF=str(SPECS / "robots" / "fr3.xml"))
    proc = subprocess.Popen(_realtime_prefix() + [str(python), str(HERE / "franka_sim_server.py")], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 60
        while not _port_open(1337):
            if proc.poll() is not None or time.monotonic() > deadline:
                out = proc.stdout.read() if proc.poll() is not None else ""
                pytest.fail(f"franka-sim did not start: {out[-2000:]}")
            time.sleep(0.1)
        yield proc
    finally:
        proc.terminate()
        try:
            out, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, _ = proc.communicate(timeout=5)
        # the server's own account (a reflex names the joint and the value it judged): shown when a test fails
        print("franka-sim log:\n" + "\n".join((out or "").splitlines()[-40:]))


class _RealtimeThread:
    """SCHED_RR priority 1 for this thread while driving, when root (restored after)."""

    def __enter__(self):
        self.old = None
        if os.geteuid() == 0 and hasattr(os, "sched_setscheduler"):
            self.old = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(1))
        return self

    def __exit__(self, *exc):
        if self.old is not None:
            os.sched_setscheduler(0, self.old[0], self.old[1])


def test_the_fr3_follows_its_posture_within_the_robots_limits(franka_sim):
    """10 s of robot time in joint velocity mode at 1 kHz: no reflex, every command within the stack's
    acceleration and jerk limits (the robot's own checks enforce them too), the goal reached, the
    stop at the end within the same limits; the robot's clock and the client's both reported."""
    with lexstack.load(FR3_VELOCITY) as controller, _RealtimeThread():
        result = FrankaDriver(controller, "127.0.0.1").run(10.0)
    print(result.as_dict())
    assert result.error is None
    assert result.ticks >= 10000 and result.stop_ticks > 0
    assert result.statuses.get("ok", 0) >= 0.99 * (result.ticks - result.stop_ticks)
    assert result.max_command_rate <= 9.0 * ROUNDING and result.max_command_jerk <= 4500.0 * ROUNDING
    assert result.final_joint_error_rad < 0.02
    assert result.robot_time_s == pytest.approx((result.ticks + result.missed_cycles) * 1e-3, abs=1e-6)
    assert result.wall_s > 0.9 * result.robot_time_s


def test_the_fr3_follows_a_10_s_trajectory_around_a_known_obstacle(franka_sim):
    """specs/fr3_trajectory.stack (its own waypoints), 10 s: no reflex, the commands
    within the limits, the trajectory tracked (after the first second, from the simulator's own start
    pose), and the flange never nearer the spec's ball than its d_min, by pinocchio's kinematics of
    the states the robot sent."""
    import pinocchio as pin
    states = []
    with lexstack.load(str(SPECS / "fr3_trajectory.stack")) as c:
        step = c.step

        def recording(state, *a, **k):
            states.append(np.array(state.q))
            return step(state, *a, **k)
        c.step = recording
        with _RealtimeThread():
            result = FrankaDriver(c, "127.0.0.1").run(10.0)
        robot = c.robot
    print(result.as_dict())
    assert result.error is None
    # a cycle the client misses (this machine is shared) is the robot's to absorb, as a real arm does:
    # counted, and on the robot's clock; many would be a reflex (the error above)
    assert result.robot_time_s == pytest.approx((result.ticks + result.missed_cycles) * 1e-3, abs=1e-6)
    assert result.missed_cycles <= 0.01 * result.ticks
    assert result.max_command_rate <= 9.0 * ROUNDING and result.max_command_jerk <= 4500.0 * ROUNDING
    assert result.tracking_error_rad["p50"] < 0.02
    model, data = robot.model, robot.model.createData()
    flange, ball = model.getFrameId("fr3_link8"), np.array([0.40, -0.33, 0.60])
    gaps = []
    for q in states[::5]:
        pin.framesForwardKinematics(model, data, q)
        gaps.append(np.linalg.norm(data.oMf[flange].translation - ball) - 0.16)
    assert min(gaps) >= 0.03 - 1e-3, min(gaps)


def test_the_fr3_follows_its_posture_in_torque_mode(franka_sim):
    """The same posture in torque mode, 10 s: the command is τ minus the model's gravity torques (the robot
    adds its own), its rate within the stack's 900 Nm/s (the robot refuses more than 1,000), no
    reflex, the goal reached and the arm brought to rest through the hierarchy at the end."""
    with lexstack.load(str(SPECS / "fr3_torque.stack")) as controller, _RealtimeThread():
        result = FrankaDriver(controller, "127.0.0.1").run(10.0)
    print(result.as_dict())
    assert result.error is None
    assert result.ticks >= 10000 and result.stop_ticks > 0
    assert result.statuses.get("ok", 0) >= 0.99 * result.ticks
    assert result.max_command_rate <= 1000.0
    assert result.final_joint_error_rad < 0.02


def test_a_starved_client_in_torque_mode_keeps_the_robots_limits(franka_sim):
    """Every 4th tick of the first 400 the client stalls 1.8 ms before stepping (a host that
    starves it): the robot runs cycles on stale torques and the arm drifts from what the
    controller expected. The torque spec keeps the torques as the robot checks them (without its
    gravity torques) and their rate in one top level that holding the last torque always meets,
    and approaches the velocity limits over 100 ms, so no tick is relaxed and no motion-limit
    reflex stops the run. Only the communication constraint (20 lost cycles in a row) may end it:
    the host's failure, not the hierarchy's. With the torque limits below the rate level, bounding
    τ only, and a one-period velocity bound, the same stalls end in tau_J_range or
    joint_velocity reflexes."""
    with lexstack.load(str(SPECS / "fr3_torque.stack")) as controller, _RealtimeThread():
        step, count = controller.step, [0]

        def starved_step(state, *a, **k):
            count[0] += 1
            if count[0] <= 400 and count[0] % 4 == 0:
                t0 = time.perf_counter()
                while time.perf_counter() - t0 < 0.0018:
                    pass
            return step(state, *a, **k)
        controller.step = starved_step
        result = FrankaDriver(controller, "127.0.0.1").run(1.0)
    print(result.as_dict())
    assert result.lost_commands >= 20, "the stalls did not starve the robot of commands"
    if result.error is not None:
        assert "communication_constraints_violation" in result.error, result.error
    assert result.statuses.get("relaxed", 0) == 0


def _faulty(controller, at: int, fault):
    """``controller`` whose step number ``at`` goes through ``fault(state) -> state`` first."""
    step, count = controller.step, [0]

    def faulty_step(state, *a, **k):
        count[0] += 1
        return step(fault(state) if count[0] == at else state, *a, **k)
    controller.step = faulty_step
    return controller


def test_a_nan_state_brakes_within_the_limits_and_is_counted(franka_sim):
    """One state with a NaN joint position: that tick is the fallback (the braking command, within the
    acceleration and jerk limits), counted; the robot accepts it and the run goes on."""
    from lexstack.runtime.controller import RobotState
    with lexstack.load(FR3_VELOCITY) as controller, _RealtimeThread():
        _faulty(controller, 500, lambda st: RobotState(np.where(np.arange(7) == 3, np.nan, st.q), st.v))
        result = FrankaDriver(controller, "127.0.0.1").run(2.0)
    assert result.error is None
    assert result.statuses.get("fallback") == 1 and controller.counters["state_faults"] == 1
    assert result.max_command_rate <= 9.0 * ROUNDING and result.max_command_jerk <= 4500.0 * ROUNDING


def test_a_5_ms_stall_of_the_client_is_counted(franka_sim):
    """The controller stalls 5 ms on one tick: the robot runs those cycles without a fresh command
    (counted as missed, the tick as late); libfranka tolerates it or stops with a reflex, which
    ``recover`` then clears — never a hang or a traceback."""
    with lexstack.load(FR3_VELOCITY) as controller, _RealtimeThread():
        _faulty(controller, 500, lambda st: (time.sleep(0.005), st)[1])
        result = FrankaDriver(controller, "127.0.0.1", recover=True).run(2.0)
    print(result.as_dict())
    # 3 here: the states the robot sent meanwhile are dropped, each a missed cycle
    assert result.late_cycles >= 1 and result.missed_cycles >= 2
    if result.error is not None:
        assert "communication_constraints_violation" in result.error and result.recovered is True
    else:
        assert result.ticks >= 2000 - result.missed_cycles


def test_the_server_killed_mid_run_ends_the_run_cleanly(franka_sim, capsys):
    """The robot's side dies 1 s into a 5 s run: the drive command stops with a clear error and exit
    code 1, no traceback, in bounded time."""
    from lexstack.cli import main
    killer = subprocess.Popen(["sh", "-c", f"sleep 1.5; kill -9 {franka_sim.pid}"])
    try:
        t0 = time.monotonic()
        code = main(["drive", FR3_VELOCITY, "--robot", "franka://127.0.0.1", "--duration", "5", "--json"])
        elapsed = time.monotonic() - t0
    finally:
        killer.wait(timeout=10)
    captured = capsys.readouterr()
    assert code == 1 and "the robot ended the run" in captured.err and "Traceback" not in captured.err
    assert elapsed < 15


def test_without_the_limits_the_robot_refuses_the_commands(franka_sim, tmp_path):
    """The same posture without acceleration and jerk rows: the first command jumps, and the robot
    (libfranka's checks, enforced by the simulator as by the arm) aborts the motion with a reflex; the
    driver says which and returns, it does not hang or raise a traceback."""
    text = Path(FR3_VELOCITY).read_text()
    bare = re.sub(r"level commands \{[^}]*\}\n", "", text)
    assert "jerk_limits" not in bare and "acceleration_limits" not in bare
    spec = tmp_path / "fr3_unlimited.stack"
    spec.write_text(bare)
    with lexstack.load(str(spec)) as controller, _RealtimeThread():
        result = FrankaDriver(controller, "127.0.0.1").run(1.0)
    assert result.error is not None and "discontinuity" in result.error, result.error


def test_a_spec_the_driver_cannot_run_is_refused_before_connecting(tmp_path):
    text = Path(FR3_VELOCITY).read_text().replace("dt 1 ms", "dt 2 ms")
    spec = tmp_path / "fr3_2ms.stack"
    spec.write_text(text)
    with lexstack.load(str(spec)) as controller, pytest.raises(DriverError, match="libfranka runs at 1 kHz"):
        FrankaDriver(controller, "127.0.0.1")
    with lexstack.load(str(SPECS / "talos_balance.stack.yaml")) as controller, \
            pytest.raises(DriverError, match="floating base"):
        FrankaDriver(controller, "127.0.0.1")
    for bad in ("127.0.0.1", "franka://127.0.0.1:1338", "ur://10.0.0.2"):
        with pytest.raises(DriverError):
            parse_robot_url(bad)
    assert parse_robot_url("franka://172.16.0.2") == "172.16.0.2"


def test_drive_without_a_robot_says_so(capsys):
    from lexstack.cli import main
    if _port_open(1337):
        pytest.skip("a server listens on 1337")
    assert main(["drive", FR3_VELOCITY, "--robot", "franka://127.0.0.1", "--duration", "0.1"]) == 1
    err = capsys.readouterr().err
    assert "cannot connect to the Franka at 127.0.0.1" in err and "Traceback" not in err


def test_braking_stops_within_the_limits():
    """The fallback's and the end-of-run stop (a velocity-mode spec with acceleration and jerk rows):
    from any speed and acceleration inside the limits to exactly zero in bounded time, every step's
    acceleration and jerk within them (what libfranka checks)."""
    from lexstack.runtime.controller import braking_command
    rng = np.random.default_rng(0)
    accel, jerk, dt = np.full(7, 9.0), np.full(7, 4500.0), 1e-3
    for _ in range(200):
        last = rng.uniform(-2.3, 2.3, 7) * rng.choice([1.0, 1e-3, 0.0], 7)
        before = last - rng.uniform(-9, 9, 7) * dt
        seq = [before, last]
        for _ in range(2000):
            seq.append(braking_command(seq[-1], seq[-2], accel, jerk, dt))
            if np.all(seq[-1] == 0):
                break
        c = np.array(seq)
        a = np.diff(c, axis=0) / dt
        assert np.all(c[-1] == 0), c[-1]
        assert np.abs(a).max() <= 9.0 * (1 + 1e-9)
        assert (np.abs(np.diff(a, axis=0)) / dt).max() <= 4500.0 * (1 + 1e-9)
        assert len(c) * dt < 2.3 / 9 + 2 * 9 / 4500 + 0.05                        # no longer than the limits need
