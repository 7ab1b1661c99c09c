"""Torque rate bounds on the torque command (torque mode): with τ = A x + b (the equations of
motion, :func:`~lexstack.compiler.tasks.equations_of_motion.torque_map`) and τ_last the torque
command sent last, τ_last − max·dt ≤ A x + b ≤ τ_last + max·dt per selected joint."""
from __future__ import annotations

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows
from .acceleration_limits import last_commands
from .equations_of_motion import torque_map

#: the spec node this family lowers
TASK = S.TorqueRateLimits


def lower(task: S.TorqueRateLimits, ctx: LoweringContext) -> Rows:
    idx = ctx.joint_indices(task.joints)
    A, b = torque_map(ctx)
    last = last_commands(ctx, 1)
    step = np.full(len(idx), task.max * ctx.dt)
    rows = ca.vertcat(*[A[i, :] for i in idx])
    offset = ca.vertcat(*[b[i] for i in idx])
    centre = ca.vertcat(*[last[i] for i in idx])
    names = [f"{task.label}[{ctx.robot.joints[i]}]" for i in idx]
    return Rows(rows, centre - ca.DM(step) - offset, centre + ca.DM(step) - offset, False, names)
