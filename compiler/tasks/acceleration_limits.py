"""Joint acceleration bounds |v̇_j| ≤ max (torque mode; thesis Table 3.2: 10 rad/s²)."""
from __future__ import annotations

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.AccelerationLimits


def lower(task: S.AccelerationLimits, ctx: LoweringContext) -> Rows:
    idx = ctx.joint_indices(task.joints)
    a = np.full(len(idx), task.max)
    names = [f"{task.label}[{ctx.robot.joints[i]}]" for i in idx]
    return Rows(ctx.on_v(ctx.select(idx)), ca.SX(ca.DM(-a)), ca.SX(ca.DM(a)), False, names)
