"""``Step.relaxed_rows``: the names of exactly the rows above the last level that the tick's answer
misses. Checked on the bundled UR5 skin stack with the ring surrounded (every cell just outside
d_min, one inside it: thesis Fig. 2.17, where the damper rows cannot all be met), against the
tick's own rows and x read back from the step (the oracle's violation is its own arithmetic)."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st

import lexstack
from lexstack.runtime.controller import RobotState, StepStatus

Q0 = np.array([0.0, -1.2, 1.0, -1.4, -1.57, 0.0])
D_MIN = 0.058
TOL = 1e-6          # the controller's RELAXED_TOL, the tolerance the docs give for "missed"


def _missed_names(controller, step) -> set[str]:
    """The names of the rows above the last level that step.x misses by more than TOL."""
    names = set()
    levels = controller.compiled.levels
    for li, (info, rows) in enumerate(zip(levels, step.levels)):
        if li == len(levels) - 1:
            continue
        y = rows.A.dot(step.x)
        miss = np.where(y > rows.ub, y - rows.ub, np.where(y < rows.lb, rows.lb - y, 0.0))
        names |= {info.row_names[i] for i in np.flatnonzero(miss > TOL)}
    return names


@settings(max_examples=15, deadline=None, derandomize=True)
@given(inside=st.integers(0, 7), depth_mm=st.floats(2.0, 15.0), spare_mm=st.floats(0.2, 2.0))
def test_the_relaxed_rows_are_the_rows_the_answer_misses(inside, depth_mm, spare_mm):
    controller = lexstack.load("ur5_skin.stack", "ur5-test1.yaml")
    controller.reset(RobotState(Q0, np.zeros(6)))
    distances = np.full(8, D_MIN + spare_mm / 1000)
    distances[inside] = D_MIN - depth_mm / 1000
    step = controller.step(RobotState(Q0, np.zeros(6)), {"skin": distances}, time_s=0.0)
    assert step.ok
    missed = _missed_names(controller, step)
    assert isinstance(step.relaxed_rows, tuple) and all(isinstance(n, str) for n in step.relaxed_rows)
    assert set(step.relaxed_rows) == missed
    assert len(step.relaxed_rows) == len(missed)            # each missed row once
    if step.status is StepStatus.RELAXED:
        assert missed and all(n.startswith("velocity_damper[") for n in missed)
    else:
        assert step.relaxed_rows == ()


def test_a_met_tick_names_no_row():
    controller = lexstack.load("ur5_skin.stack", "ur5-test1.yaml")
    controller.reset(RobotState(Q0, np.zeros(6)))
    step = controller.step(RobotState(Q0, np.zeros(6)), {"skin": np.full(8, np.inf)}, time_s=0.0)
    assert step.status is StepStatus.OK and step.relaxed_rows == ()
    assert _missed_names(controller, step) == set()
