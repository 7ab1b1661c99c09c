"""Joint posture / trajectory tracking (thesis T3).

Velocity mode: q̇_j = [q̇_ref,j] − K (q_j − q_ref,j) (feedforward optional).
Torque mode:   v̇_j = kp (q_ref,j − q_j) + kd (v_ref,j − v_j).
"""
from __future__ import annotations

import casadi as ca

from lexstack.dsl import spec as S

from .. import records as R
from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.Posture


def lower(task: S.Posture, ctx: LoweringContext) -> Rows:
    idx = ctx.joint_indices(task.joints)
    n = ctx.n_act
    q_ref = ctx.param(f"ref_{task.reference}_q", n, 1, R.JointReference(task.reference, "q"),
                      f"joint reference '{task.reference}' [rad]")
    v_ref = ctx.param(f"ref_{task.reference}_v", n, 1, R.JointReference(task.reference, "v"),
                      f"joint reference velocity '{task.reference}' [rad/s]")
    e = ca.vertcat(*[ctx.joint_error(i, q_ref[i]) for i in idx])      # q − q_ref, wrapped when continuous
    v = ca.vertcat(*[ctx.v[ctx.v_index(i)] for i in idx])
    vr = ca.vertcat(*[v_ref[i] for i in idx])
    names = [f"{task.label}[{ctx.robot.joints[i]}]" for i in idx]
    A = ctx.on_v(ctx.select(idx))
    if ctx.mode == "velocity":
        b = -task.gain * e + (vr if task.feedforward else 0)
    else:
        kp, kd = ctx.gains(task)
        b = -kp * e + kd * ((vr if task.feedforward else 0) - v)
    return Rows(A, b, b, True, names)
