"""Joint velocity limits |v_j| ≤ scale · v_max,j (or a uniform ``max``).

Velocity mode: bounds on the command. Torque mode: v̇ ∈ [(−v_max − v)/dt, (v_max − v)/dt],
which keeps the velocity within bounds after one period.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.VelocityLimits


def lower(task: S.VelocityLimits, ctx: LoweringContext) -> Rows:
    idx = ctx.joint_indices(task.joints)
    vmax = (np.full(len(idx), task.max) if task.max is not None else ctx.robot.velocity_limits()[idx]) * task.scale
    names = [f"{task.label}[{ctx.robot.joints[i]}]" for i in idx]
    A = ctx.on_v(ctx.select(idx))
    if ctx.mode == "velocity":
        return Rows(A, ca.SX(ca.DM(-vmax)), ca.SX(ca.DM(vmax)), False, names)
    v = ca.vertcat(*[ctx.v[ctx.v_index(i)] for i in idx])
    return Rows(A, (ca.DM(-vmax) - v) / ctx.dt, (ca.DM(vmax) - v) / ctx.dt, False, names)
