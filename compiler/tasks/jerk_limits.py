"""Joint jerk bounds on the velocity command (velocity mode): the second difference over the last
two commands sent, |q̇ − 2 q̇₁ + q̇₂| ≤ max · dt², i.e. the command's acceleration changes by at
most max·dt per tick."""
from __future__ import annotations

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows
from .acceleration_limits import last_commands

#: the spec node this family lowers
TASK = S.JerkLimits


def lower(task: S.JerkLimits, ctx: LoweringContext) -> Rows:
    idx = ctx.joint_indices(task.joints)
    j = np.full(len(idx), task.max) * ctx.dt ** 2
    names = [f"{task.label}[{ctx.robot.joints[i]}]" for i in idx]
    c1, c2 = last_commands(ctx, 1), last_commands(ctx, 2)
    centre = ca.vertcat(*[2 * c1[i] - c2[i] for i in idx])
    return Rows(ctx.on_v(ctx.select(idx)), centre - ca.DM(j), centre + ca.DM(j), False, names)
