"""Joint position limits.

Continuous and unbounded joints get no rows.

Velocity mode (thesis T1): K (q_min + margin − q) ≤ q̇ ≤ K (q_max − margin − q), K in /s.
Torque mode: bounds on v̇ that stop the joint at its limit within one period dt,
v̇ ∈ [2 (q_min − q − v dt) / dt², 2 (q_max − q − v dt) / dt²] (position-limit
acceleration bounds, Table 3.2 footnote).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.JointLimits


def lower(task: S.JointLimits, ctx: LoweringContext) -> Rows:
    lo, hi = ctx.robot.position_limits()
    # joints without limits (continuous, or unbounded in the robot file) get no rows
    idx = [i for i in ctx.joint_indices(task.joints) if np.isfinite(lo[i]) or np.isfinite(hi[i])]
    lo = np.asarray(lo)[idx] + task.margin
    hi = np.asarray(hi)[idx] - task.margin
    if not idx:
        return Rows(ca.SX.zeros(0, ctx.n), ca.SX.zeros(0, 1), ca.SX.zeros(0, 1), False, [])
    q = ca.vertcat(*[ctx.joint_position(i) for i in idx])
    names = [f"{task.label}[{ctx.robot.joints[i]}]" for i in idx]
    if ctx.mode == "velocity":
        K = task.gain
        return Rows(ctx.on_v(ctx.select(idx)), K * (ca.DM(lo) - q), K * (ca.DM(hi) - q), False, names)
    v = ca.vertcat(*[ctx.v[ctx.v_index(i)] for i in idx])
    dt = ctx.dt
    return Rows(ctx.on_v(ctx.select(idx)), 2 * (ca.DM(lo) - q - v * dt) / dt ** 2,
                2 * (ca.DM(hi) - q - v * dt) / dt ** 2, False, names)
