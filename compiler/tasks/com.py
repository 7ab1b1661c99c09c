"""Drive the centre of mass to a target (world frame).

Velocity mode: J_c q̇ = −K (c − c*).  Torque mode: J_c v̇ = kp (c* − c) − kd J_c v − J̇_c v.
The target is a frame_target's position, or ``initial`` (the CoM at start).
"""
from __future__ import annotations


from lexstack.dsl import spec as S

from .. import records as R
from ..lowering import LoweringContext, Rows
from .frame_position import AXES

#: the spec node this family lowers
TASK = S.CenterOfMass


def lower(task: S.CenterOfMass, ctx: LoweringContext) -> Rows:
    rows = [AXES[a] for a in task.axes]
    target = ctx.param("com_initial", 3, 1, R.InitialCom(), "CoM at start, world, m") if task.target == "initial" \
        else ctx.target_position(task.target, None)
    names = [f"{task.label}[{'xyz'[r]}]" for r in rows]
    if ctx.mode == "velocity":
        c = ctx.kin.com()
        J = ctx.kin.jacobian(c)
        b = -task.gain * (ctx.kin.at_zero(c) - target)
        return Rows(ctx.on_v(J[rows, :]), b[rows], b[rows], True, names)
    c, J, dJv = ctx.com_terms()
    kp, kd = ctx.gains(task)
    b = kp * (target - c) - kd * (J @ ctx.v) - dJv
    return Rows(ctx.on_v(J[rows, :]), b[rows], b[rows], True, names)
