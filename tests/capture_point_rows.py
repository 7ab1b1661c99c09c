"""The bound that a stack's capture-point rows put on B_i ξ, read from the compiled rows
(shared by the tests of the robust and the chance rows over the whole capture point)."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from lexstack.compiler.inputs import TickInputs
from lexstack.compiler.records import support_polygon
from lexstack.dsl import load_spec


def polygon_at(compiled, model, q, label: str, spec=None):
    """(B (E×2), b (E), z) of capture-point task ``label``'s support polygon at q, computed here:
    its contacts' corners where pinocchio's frame placements put them (``model``), their convex
    hull by the monotone chain of lexstack.compiler.records (the compiled function builds the same
    polygon in its own code: tests/test_support_polygon.py) shrunk by the task's margin, and their
    mean height. The support and the margin are the task's in ``spec`` (a dsl Spec; None: the
    bundled Talos robust stack's, which every Talos variant of these tests shares)."""
    if spec is None:
        spec = _talos_spec()
    task = next(t for _, t in spec.tasks() if getattr(t, "label", None) == label)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    corners = []
    for name in task.support:
        contact = spec.contact(name)
        placement = data.oMf[model.getFrameId(contact.frame)]
        corners += [placement.act(np.asarray(c, dtype=float)) for c in contact.corners]
    pts = np.array(corners)
    B, b = support_polygon(pts[:, :2], task.margin, len(pts))
    return B, b, float(pts[:, 2].mean())


_specs: dict = {}


def capture_point_horizon(spec) -> float:
    """Δt of eq. 3.2 [s] that ``spec``'s capture point looks ahead: its ``horizon``, else the
    control period (the oracles' capture point ξ = c + (Δt + s) ċ + s Δt c̈ uses the same)."""
    task = next(t for _, t in spec.tasks() if t.KIND == "capture_point")
    return task.horizon if task.horizon is not None else spec.control.dt


def with_horizon(spec, horizon):
    """``spec`` with its capture points' ``horizon`` set to ``horizon`` [s] (None: the control period)."""
    import dataclasses
    levels = tuple(dataclasses.replace(lv, tasks=tuple(
        dataclasses.replace(t, horizon=horizon) if t.KIND == "capture_point" else t for t in lv.tasks))
        for lv in spec.levels)
    return dataclasses.replace(spec, levels=levels)


def _talos_spec():
    if "talos" not in _specs:
        from conftest import SPECS
        _specs["talos"] = load_spec(SPECS / "talos_robust.stack.yaml")
    return _specs["talos"]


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
    B, b, z = polygon_at(compiled, model, q, task.label)
    E = B.shape[0]
    finite = np.isfinite(b)
    with np.errstate(invalid="ignore"):
        ends = [A[k * E:(k + 1) * E] @ x + b - ub[k * E:(k + 1) * E] for k in ((0, 1) if A.shape[0] > E else (0, 0))]
    y = A[2 * E:] @ x
    assert np.all(y >= lb[2 * E:] - 1e-9) and np.all(y <= ub[2 * E:] + 1e-9)
    return B[finite], z, np.maximum(*ends)[finite], (A, ub, E)
