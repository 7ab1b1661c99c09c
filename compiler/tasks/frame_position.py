"""Drive a frame's origin to a target position (world frame).

Velocity mode: J_p q̇ = −K (p − p*).
Torque mode:   J_p v̇ = kp (p* − p) − kd J_p v − J̇_p v.
``axes`` keeps only some world axes.
"""
from __future__ import annotations


from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.FramePosition

AXES = {"x": 0, "y": 1, "z": 2}


def lower(task: S.FramePosition, ctx: LoweringContext) -> Rows:
    rows = [AXES[a] for a in task.axes]
    target = ctx.target_position(task.target, task.frame)
    names = [f"{task.label}[{'xyz'[r]}]" for r in rows]
    if ctx.mode == "velocity":
        pose = ctx.kin.frame_pose(task.frame)
        J = ctx.kin.jacobian(pose.p)
        e = ctx.kin.at_zero(pose.p) - target
        b = -task.gain * e
        return Rows(ctx.on_v(J[rows, :]), b[rows], b[rows], True, names)
    p, _, J6, dJv = ctx.frame_terms(task.frame)
    kp, kd = ctx.gains(task)
    J = J6[:3, :]
    b = kp * (target - p) - kd * (J @ ctx.v) - dJv[:3]
    return Rows(ctx.on_v(J[rows, :]), b[rows], b[rows], True, names)
