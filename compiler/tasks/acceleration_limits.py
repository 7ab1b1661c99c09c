"""Joint acceleration bounds |v̇_j| ≤ max (thesis Table 3.2: 10 rad/s²).

Torque mode: bounds on the decision v̇. Velocity mode: bounds on the command's change from the
last command sent, q̇_last − max·dt ≤ q̇ ≤ q̇_last + max·dt, so a robot that rejects
discontinuous velocity commands gets none from the hierarchy itself.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from .. import records as R
from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.AccelerationLimits


def last_commands(ctx: LoweringContext, back: int) -> ca.SX:
    """The joint command sent ``back`` ticks ago (n_act × 1: velocities [rad/s] in velocity mode,
    torques [N m] in torque mode), a tick parameter."""
    n = ctx.robot.n_actuated
    what = "velocity command [rad/s]" if ctx.mode == "velocity" else "torque command [N m]"
    return ctx.param(f"joint_command_{back}", n, 1, R.LastCommand(back, n),
                     f"the joint {what} sent {back} tick(s) ago")


def lower(task: S.AccelerationLimits, ctx: LoweringContext) -> Rows:
    idx = ctx.joint_indices(task.joints)
    a = np.full(len(idx), task.max)
    names = [f"{task.label}[{ctx.robot.joints[i]}]" for i in idx]
    A = ctx.on_v(ctx.select(idx))
    if ctx.mode == "velocity":
        last = last_commands(ctx, 1)
        c = ca.vertcat(*[last[i] for i in idx])
        return Rows(A, c - ca.DM(a) * ctx.dt, c + ca.DM(a) * ctx.dt, False, names)
    return Rows(A, ca.SX(ca.DM(-a)), ca.SX(ca.DM(a)), False, names)
