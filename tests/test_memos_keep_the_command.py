"""What a controller keeps from tick to tick never changes its command: on states read through a
state estimator's noise (no two ticks alike), a controller whose memos are emptied before every
tick gives the same commands as one that keeps them — bit for bit for the inputs' memos (they hold
the structure of what a tick computes, never a value of an earlier state), and to the solvers'
accuracy for the solver's memory (warm starts, the screened QP's rows: they change where a solve
starts, not where it ends)."""
from __future__ import annotations

import numpy as np
import pytest

import lexstack
from lexstack.runtime.hqp.relaxed import MET

from noisy_replay import noisy_talos_run

TICKS = 400     # the capture-point rows are first active on tick ~154 of this run
#: a level's ‖w‖² above this (w ~ 10× DAQP's primal tolerance) and at most MET is met only within MET
EDGE = 1e-16


@pytest.fixture(scope="module", params=["talos_robust.stack.yaml", "talos_balance.stack.yaml"])
def noisy_run(request):
    """(spec path, scenario path, the states a closed-loop run's controller read through the
    estimator's noise)."""
    return noisy_talos_run(request.param, TICKS)


def _replay(spec, scenario, states, before_tick=None):
    controller = lexstack.load(spec, scenario)
    out = []
    for q, v, t in states:
        if before_tick is not None:
            before_tick(controller)
        step = controller.step(lexstack.RobotState(q, v), time_s=t)
        out.append((step.status, np.array(step.command), dict(step.violations)))
    return out


def _forget_inputs(controller):
    controller.tick_inputs._memo.clear()
    if controller.references is not None:          # made at the first tick
        controller.references._still = None


def test_the_inputs_memos_keep_the_command_bit_for_bit(noisy_run):
    spec, scenario, states = noisy_run
    kept = _replay(spec, scenario, states)
    emptied = _replay(spec, scenario, states, _forget_inputs)
    assert len(kept) == len(states) >= TICKS - 1
    for (status_a, a, _), (status_b, b, _) in zip(kept, emptied):
        assert status_a == status_b
        assert np.array_equal(a, b)


def test_the_solvers_memory_changes_no_command_beyond_its_accuracy(noisy_run):
    """The solver forgets everything before every tick (its first attempt is then cold); on the
    ticks both call OK the commands agree to 1e-9 of their size — except where a level above the
    last is met only within MET (‖w‖² between EDGE and MET in either answer: the one QP is feasible
    there only at the edge of DAQP's tolerance, and whether it or the frozen QP answers depends on
    where a solve started). Those ticks are few (one in the 400 of the balance run), and both
    answers meet the level within MET."""
    spec, scenario, states = noisy_run
    kept = _replay(spec, scenario, states)
    cold = _replay(spec, scenario, states, lambda c: (_forget_inputs(c), c.solver.forget()))
    both_ok = edge = 0
    for (status_a, a, viol_a), (status_b, b, viol_b) in zip(kept, cold):
        if status_a.name == status_b.name == "OK":
            both_ok += 1
            above = list(viol_a)[:-1]
            if any(EDGE < max(viol_a[k], viol_b[k]) for k in above):
                edge += 1
                assert all(max(viol_a[k], viol_b[k]) <= MET for k in above)
                continue
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * (1 + np.abs(b).max()))
    assert both_ok >= 0.8 * len(states)
    assert edge <= 0.01 * len(states)
