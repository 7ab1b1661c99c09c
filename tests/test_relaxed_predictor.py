"""Which QP a tick tries first (runtime/hqp/predictor.py): the order changes what a relaxed tick
costs, never the command — on states read through a state estimator's noise, where the relaxed
ticks are scattered among met ones — and the threshold calibrates itself as documented."""
from __future__ import annotations

import numpy as np
import pytest

import lexstack
from lexstack.compiler.tick_problem import TickProblem
from lexstack.runtime.hqp import LevelProblem
from lexstack.runtime.hqp.predictor import STEP, RelaxedPredictor
from lexstack.runtime.hqp.relaxed import MET

from noisy_replay import noisy_talos_run

TICKS = 500     # the capture-point rows are first active on tick ~154 of this run
EDGE = 1e-16    # a level's ‖w‖² above this and at most MET is met only within MET (test_memos_keep_the_command)


@pytest.fixture(scope="module", params=["talos_robust.stack.yaml", "talos_balance.stack.yaml"])
def noisy_states(request):
    return noisy_talos_run(request.param, TICKS)


def _replay(spec, scenario, states, predicting: bool):
    controller = lexstack.load(spec, scenario)
    if not predicting:
        controller.solver.predictor.predicts = lambda problem: False
    out = []
    for q, v, t in states:
        step = controller.step(lexstack.RobotState(q, v), time_s=t)
        out.append((step.status.name, np.array(step.command), dict(step.violations), step.qp_solves))
    return out, controller.solver.predictor


def test_the_order_of_the_qps_changes_no_command(noisy_states):
    """A controller whose predictor orders the QPs against one that always tries the one QP first:
    the same statuses on every tick, the same command to 1e-9 of its size on every tick (relaxed ones
    included) but the few where a level is met only within MET (there the answer may come from the
    frozen QP or the one QP, both within MET); the predictor called some relaxed ticks in advance, and
    those ticks took fewer QPs."""
    spec, scenario, states = noisy_states
    ordered, predictor = _replay(spec, scenario, states, True)
    plain, _ = _replay(spec, scenario, states, False)
    relaxed = edge = 0
    for (status_a, a, viol_a, _), (status_b, b, viol_b, _) in zip(ordered, plain):
        assert status_a == status_b
        relaxed += status_a == "RELAXED"
        above = list(viol_a)[:-1]
        if any(EDGE < max(viol_a[k], viol_b[k]) <= MET for k in above):
            edge += 1
            continue
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * (1 + np.abs(b).max()))
    assert relaxed >= 5 and edge <= 0.01 * len(states)
    assert predictor.hits >= 1
    solves_ordered = sum(s for status, _, _, s in ordered if status == "RELAXED")
    solves_plain = sum(s for status, _, _, s in plain if status == "RELAXED")
    assert solves_ordered < solves_plain


def _problem(n: int, watched_shift: float) -> TickProblem:
    """Three levels: hard equalities, a soft inequality level (the watched one: x₀ ≤ shift), a task."""
    hard = LevelProblem(np.eye(n)[:1], np.zeros(1), np.zeros(1), np.ones(1, bool), True, "hard")
    watched = LevelProblem(np.eye(n)[1:2], np.full(1, -np.inf), np.full(1, watched_shift), np.zeros(1, bool),
                           False, "watched")
    task = LevelProblem(np.eye(n), np.ones(n), np.ones(n), np.ones(n, bool), False, "task")
    return TickProblem.of_levels([hard, watched, task], n)


def test_the_threshold_is_set_by_a_miss_and_moves_by_step():
    """The previous answer's miss of this tick's watched rows is the signal. No threshold before the
    first miss (nothing predicted), a miss sets it to its signal, a false alarm raises it by STEP,
    a further miss lowers it by STEP, a hit leaves it; a miss with a signal ≤ 0 teaches nothing, and
    an answer of another structure gives no signal."""
    n = 4
    x = np.full(n, 1.0)                       # x₁ = 1: misses "x₁ ≤ shift" by 1 − shift
    p = RelaxedPredictor()
    prob = _problem(n, 0.8)
    assert not p.predicts(prob) and p.signal is None
    p.learn(prob, x, relaxed=True, attempted_first=True)          # no signal yet: nothing learned
    assert p.threshold is None
    assert not p.predicts(prob) and p.signal == pytest.approx(0.2)
    p.learn(prob, x, relaxed=True, attempted_first=True)          # a miss
    assert p.threshold == pytest.approx(0.2) and p.misses == 1
    assert p.predicts(_problem(n, 0.5))                           # signal 0.5 > 0.2
    p.learn(prob, x, relaxed=False, attempted_first=False)        # a false alarm
    assert p.threshold == pytest.approx(0.2 * STEP) and p.false_alarms == 1
    assert p.predicts(_problem(n, 0.5))
    p.learn(prob, x, relaxed=True, attempted_first=False)         # a hit
    assert p.threshold == pytest.approx(0.2 * STEP) and p.hits == 1
    assert not p.predicts(_problem(n, 0.9))                       # signal 0.1: under the threshold
    p.learn(prob, x, relaxed=True, attempted_first=True)          # a miss
    assert p.threshold == pytest.approx(0.2) and p.misses == 2
    assert not p.predicts(_problem(n, 1.5))                       # x meets the rows: signal −0.5
    p.learn(prob, x, relaxed=True, attempted_first=True)
    assert p.threshold == pytest.approx(0.2) and p.misses == 2
    other = TickProblem.of_levels(_problem(n + 1, 0.0).levels, n + 1)
    assert not p.predicts(other) and p.signal is None
    p.forget()
    assert p.threshold is None and not p.predicts(prob)
