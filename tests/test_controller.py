"""The public controller: typed steps, validated inputs, counted faults, the documented fallback."""
from __future__ import annotations

import math

import numpy as np
import pytest

import lexstack
from lexstack import RobotState, StepStatus

from conftest import SPECS

_cache: dict = {}


def ur5() -> lexstack.Controller:
    if "ur5" not in _cache:
        _cache["ur5"] = lexstack.load(SPECS / "ur5_skin.stack", SPECS / "scenarios" / "ur5-test2.yaml")
    c = _cache["ur5"]
    c.reset(RobotState(np.zeros(6), np.zeros(6)))
    return c


def damper_rows(c: lexstack.Controller, step) -> tuple[np.ndarray, np.ndarray]:
    """(A, ub) of the damper task in this step's rows."""
    for li, lv in enumerate(c.levels):
        for t in lv.tasks:
            if t.kind == "velocity_damper":
                r = step.levels[li]
                return r.A[t.start:t.stop].copy(), r.ub[t.start:t.stop].copy()
    raise KeyError("velocity_damper")


def test_load_introspect_and_step():
    c = ur5()
    assert c.mode == "velocity" and len(c.joints) == 6
    assert [lv.name for lv in c.levels] == ["joint_limits", "velocity_damper", "posture"]
    names = {i.name: i for i in c.inputs}
    assert names["skin"].shape == (8,) and names["skin"].unit == "m" and names["q"].kind == "state"
    step = c.step(RobotState(np.zeros(6), np.zeros(6)), {"skin": np.full(8, math.inf)})
    assert step.status is StepStatus.OK and step.ok
    assert step.command.shape == (6,) and step.joints == c.joints
    assert set(step.violations) == {"joint_limits", "velocity_damper", "posture"}
    assert step.timings.total >= step.timings.solve > 0
    # every field of a solved step (the controller builds it positionally)
    assert step.mode == "velocity" and step.time == 0.0 and step.x is not None and step.qp_solves >= 1
    np.testing.assert_array_equal(step.command, step.x)
    assert step.command is not step.x
    assert step.relaxed_rows == () and step.faults == () and step.reason is None and step.problem is None
    assert isinstance(step.timings, lexstack.runtime.controller.Timings)
    assert [lv.A.shape[0] for lv in step.levels] == [lv.n_rows for lv in c.levels]


def test_an_obstacle_reading_bounds_the_approach_velocity():
    """A reading within range gives the cell a finite bound K (d − d_min) on its approach rate,
    and the command keeps it."""
    c = ur5()
    far = c.step(RobotState(np.zeros(6), np.zeros(6)), {"skin": np.full(8, math.inf)})
    _, ub_far = damper_rows(c, far)
    d = np.full(8, math.inf)
    d[2] = 0.059                                     # 1 mm beyond d_min
    near = c.step(RobotState(np.zeros(6), np.zeros(6)), {"skin": d})
    A, ub = damper_rows(c, near)
    rays = c.compiled.cells["skin"][2].rays          # one row per direction the cell looks along
    cell = slice(2 * rays, 3 * rays)
    assert np.isinf(ub_far).all() and np.isfinite(ub[cell]).all()
    assert np.isinf(np.delete(ub, np.arange(2 * rays, 3 * rays))).all()
    assert (A[cell] @ near.x <= ub[cell] + 1e-7).all()


@pytest.mark.parametrize("reading,kind", [
    ([math.nan] + [math.inf] * 7, "nan"),
    ([-1.0] + [math.inf] * 7, "negative"),
    ([0.03, -0.2] + [math.inf] * 6, "negative"),
    ([math.inf] * 5, "shape"),
    (None, "missing"),
])
def test_bad_readings_are_counted_faults_with_the_hold_command(reading, kind):
    c = ur5()
    sensors = {} if reading is None else {"skin": np.array(reading)}
    state = RobotState(np.array([0.1, -1.0, 1.2, 0.0, 0.5, 0.0]), np.zeros(6))
    step = c.step(state, sensors)
    assert step.status is StepStatus.FALLBACK
    assert np.array_equal(step.command, np.zeros(6))             # hold: zero joint velocity
    assert any(f.kind == kind and f.sensor == "skin" for f in step.faults)
    assert c.counters["sensor_faults"] == 1 and c.counters["fallback_ticks"] == 1
    assert step.x is None                                         # nothing solved with a row missing
    # the next valid tick solves the whole stack again, damper rows included
    ok = c.step(state, {"skin": np.full(8, 0.059)})
    assert ok.ok
    A, ub = damper_rows(c, ok)
    assert A.shape == (8 * c.compiled.cells["skin"][0].rays, 6) and np.isfinite(ub).all()


def test_torque_fallback_is_gravity_compensation_then_the_last_torque():
    c = lexstack.load(SPECS / "talos_balance.stack.yaml", SPECS / "scenarios" / "balance-test2.yaml")
    q = c.robot.posture("half_sitting")
    v = np.zeros(c.robot.nv)
    c.reset(RobotState(q, v))
    first = c.step(RobotState(q * np.nan, v))                     # a broken state before any valid tick
    assert first.status is StepStatus.FALLBACK and c.counters["state_faults"] == 1
    assert first.command.shape == (c.robot.n_actuated,) and np.isfinite(first.command).all()
    good = c.step(RobotState(q, v))
    assert good.ok
    again = c.step(RobotState(q, v * np.nan))
    assert again.status is StepStatus.FALLBACK
    np.testing.assert_array_equal(again.command, good.command)


def test_wrong_sizes_and_names_are_input_errors():
    c = ur5()
    with pytest.raises(lexstack.InputError, match="shape"):
        c.step(RobotState(np.zeros(5), np.zeros(6)), {"skin": np.full(8, math.inf)})
    with pytest.raises(lexstack.InputError, match="unknown sensor"):
        c.step(RobotState(np.zeros(6), np.zeros(6)), {"skni": np.full(8, math.inf)})
    with pytest.raises(lexstack.InputError, match="unknown reference"):
        c.step(RobotState(np.zeros(6), np.zeros(6)), {"skin": np.full(8, math.inf)}, {"trajectroy": np.zeros(6)})
    assert issubclass(lexstack.InputError, lexstack.LexstackError)


def test_a_reference_update_moves_the_posture_target():
    c = ur5()
    goal = np.array([0.3, -1.0, 1.0, 0.0, 0.0, 0.0])
    step = c.step(RobotState(np.zeros(6), np.zeros(6)), {"skin": np.full(8, math.inf)}, {"trajectory": goal})
    assert step.ok and np.all(np.sign(step.command[:3]) == np.sign(goal[:3]))


def test_load_takes_spec_text_and_from_compiled(tmp_path):
    text = (SPECS / "ur5_skin.stack").read_text()
    c = lexstack.load(text)
    c.compiled.save(tmp_path / "ur5")
    d = lexstack.Controller.from_compiled(tmp_path / "ur5")
    state = RobotState(np.array([0.1, -1.0, 1.2, 0.0, 0.5, 0.0]), np.zeros(6))
    a = c.step(state, {"skin": np.full(8, 0.07)})
    b = d.step(state, {"skin": np.full(8, 0.07)})
    np.testing.assert_allclose(a.command, b.command, atol=1e-9)


def test_failed_steps_carry_the_problem():
    from lexstack.runtime.hqp import QPBackend, QPError

    class Broken(QPBackend):
        name = "broken"

        def solve(self, *a, **kw):
            raise QPError("injected")
    c = ur5()
    c.solver.backend, c.solver.backup = Broken(), None
    try:
        step = c.step(RobotState(np.zeros(6), np.zeros(6)), {"skin": np.full(8, math.inf)})
    finally:
        _cache.clear()
    assert step.status is StepStatus.FAILED and step.problem is not None
    assert [p.name for p in step.problem] == ["joint_limits", "velocity_damper", "posture"]
    assert np.array_equal(step.command, np.zeros(6)) and c.counters["solver_failures"] == 1


def test_parameters_fixed_in_a_run_are_filled_again_after_a_reset_and_a_new_model():
    """Contact poses at start and the uncertain links' inertias are filled once per run, not per
    tick: a reset at another state, or another controller model, must still reach the rows."""
    import pinocchio as pin

    from lexstack.compiler.inputs import perturbed_model
    c = lexstack.load(SPECS / "talos_robust.stack.yaml")
    ti, compiled = c.tick_inputs, c.compiled
    assert {s.name for s in compiled.params if s.input.fixed_in_run()} >= {"left_sole_p0", "capture_point_links_m"}

    def packed(name):
        a, b = compiled.param_offsets[name]
        return ti._buffer[a:b].copy()

    def run_from(q):
        ti.reset(q)
        for _ in range(3):          # a few ticks of a run at other states: the fixed slots stay
            ti.pack(q + 0.01 * np.r_[np.zeros(7), np.ones(c.robot.nq - 7)], np.zeros(c.robot.nv), {},
                    c.references.joint_refs(0.0), c.references.targets)
        return packed("left_sole_p0"), packed("capture_point_links_m")

    q_a = pin.neutral(c.robot.model)
    c.reset(RobotState(q_a, np.zeros(c.robot.nv)))              # the controller's references
    q_b = q_a.copy()
    q_b[0] += 0.1                                                    # the base 10 cm further in x
    fid = c.robot.model.getFrameId("left_sole_link")
    data = c.robot.model.createData()
    for q in (q_a, q_b, q_a):
        p0, _ = run_from(q)
        pin.framesForwardKinematics(c.robot.model, data, q)
        np.testing.assert_allclose(p0, data.oMf[fid].translation, atol=1e-12)
    heavier = perturbed_model(c.robot, np.full(c.robot.model.njoints - 1, 0.1))
    ti.set_model(heavier)                       # within the run: no reset
    ti.pack(q_a, np.zeros(c.robot.nv), {}, c.references.joint_refs(0.0), c.references.targets)
    m = packed("capture_point_links_m")
    joints = compiled.params[[s.name for s in compiled.params].index("capture_point_links_m")].input.joints
    np.testing.assert_allclose(m, [heavier.inertias[j].mass for j in joints])
    assert not np.allclose(m, [c.robot.model.inertias[j].mass for j in joints])
