"""The bound that a stack's capture-point rows put on B_i ξ, read from the compiled rows
(shared by the tests of the robust and the chance rows over the whole capture point)."""
from __future__ import annotations

import numpy as np

from lexstack.compiler.inputs import TickInputs


def row_bounds(compiled, robot, model, q, v, dv, last_dv=None):
    """(B (E×2), z, bound per finite edge: the larger of its two rows' bounds on B_i ξ, rows) with
    ``last_dv`` as the v̇ of the last solved tick (None: a first tick). The bound holds where the
    task's other rows (|v̇ − last v̇| ≤ accel_step, ``terms all``) do: checked here."""
    ti = TickInputs(compiled, robot, model)
    ti.reset(q)
    if last_dv is not None:
        ti.previous = np.concatenate([last_dv, np.zeros(compiled.n - robot.nv)])
    values = ti.values(q, v, {}, {"initial": (q[7:], np.zeros(robot.n_actuated))},
                       {"target": (np.zeros(3), np.eye(3))})
    rows = compiled.evaluate(values)
    li, task = next((li, t) for li, lv in enumerate(compiled.levels) for t in lv.tasks if t.kind == "capture_point")
    A, lb, ub = (r[task.start:task.stop] for r in (rows[li].A, rows[li].lb, rows[li].ub))
    x = np.zeros(compiled.n)
    x[:robot.nv] = dv
    B, b = values[f"{task.label}_B"], values[f"{task.label}_b"]
    z = float(np.ravel(values[f"{task.label}_z"])[0])
    E = B.shape[0]
    finite = np.isfinite(b)
    with np.errstate(invalid="ignore"):
        ends = [A[k * E:(k + 1) * E] @ x + b - ub[k * E:(k + 1) * E] for k in ((0, 1) if A.shape[0] > E else (0, 0))]
    y = A[2 * E:] @ x
    assert np.all(y >= lb[2 * E:] - 1e-9) and np.all(y <= ub[2 * E:] + 1e-9)
    return B[finite], z, np.maximum(*ends)[finite], (A, ub, E)
