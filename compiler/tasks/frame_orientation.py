"""Drive a frame's orientation to a target (world frame).

Error e = log(R R*ᵀ) (rotation vector, world frame, rad).
Velocity mode: J_ω q̇ = −K e.  Torque mode: J_ω v̇ = −kp e − kd J_ω v − J̇_ω v.
"""
from __future__ import annotations

import casadi as ca

from lexstack.dsl import spec as S

from ..kinematics import log3
from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.FrameOrientation


def lower(task: S.FrameOrientation, ctx: LoweringContext) -> Rows:
    Rt = ctx.target_rotation(task.target, task.frame)
    names = [f"{task.label}[{a}]" for a in ("rx", "ry", "rz")]
    if ctx.mode == "velocity":
        pose = ctx.kin.frame_pose(task.frame)
        Jw = ctx.kin.jacobian(_angular_probe(ctx, pose))
        e = log3(ctx.kin.at_zero(pose.R) @ Rt.T)
        b = -task.gain * e
        return Rows(ctx.on_v(Jw), b, b, True, names)
    _, R, J6, dJv = ctx.frame_terms(task.frame)
    kp, kd = ctx.gains(task)
    Jw = J6[3:, :]
    e = log3(R @ Rt.T)
    b = -kp * e - kd * (Jw @ ctx.v) - dJv[3:]
    return Rows(ctx.on_v(Jw), b, b, True, names)


def _angular_probe(ctx: LoweringContext, pose) -> ca.SX:
    """A 3-vector whose Jacobian is the frame's world angular-velocity Jacobian.

    With R(ε) = R (I + [ω_local ε]×) to first order, the world angular velocity is the
    axial vector of Ṙ Rᵀ; taking vee(R(ε) R₀ᵀ) gives exactly that at ε = 0.
    """
    R = pose.R
    R0 = ctx.kin.at_zero(R)
    W = R @ R0.T
    return 0.5 * ca.vertcat(W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1])
