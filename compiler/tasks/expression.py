"""User expression tasks: e(q) built from the spec's expression, differentiated by CasADi.

For ``lhs op rhs`` let e = lhs − rhs (``in [lo, hi]``: e = lhs with bounds lo, hi).
Velocity mode (ė = J q̇):  ``==``: J q̇ = −K e;  ``<=``: J q̇ ≤ −K e;  ``>=``: J q̇ ≥ −K e;
``in``: K (lo − e) ≤ J q̇ ≤ K (hi − e). The inequality form is the velocity damper:
a satisfied constraint stays satisfied. Torque mode (ë = J v̇ + J̇ v) likewise with
−kp e − kd ė in place of −K e.
"""
from __future__ import annotations

import casadi as ca

from lexstack.dsl import expr as ex
from lexstack.dsl import spec as S

from ..kinematics import SymbolicKinematics
from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.Expression


def build(e: ex.Expr, kin: SymbolicKinematics) -> ca.SX:
    """The CasADi expression of ``e`` (increments still inside; use kin.at_zero to evaluate)."""
    if isinstance(e, ex.Num):
        return ca.SX(e.value)
    if isinstance(e, ex.Sym):
        if e.name == "q":
            return kin.joint_positions()
        if e.name == "com":
            return kin.com()
        raise ValueError(f"unknown symbol {e.name}")
    if isinstance(e, ex.Vector):
        return ca.vertcat(*[build(i, kin) for i in e.items])
    if isinstance(e, ex.Call):
        if e.func == "position":
            return kin.frame_pose(e.args[0].name).p
        if e.func == "rotation":
            return kin.frame_pose(e.args[0].name).R
        args = [build(a, kin) for a in e.args]
        if e.func == "norm":
            return ca.norm_2(args[0])
        if e.func == "dot":
            return ca.dot(args[0], args[1])
        if e.func == "sin":
            return ca.sin(args[0])
        if e.func == "cos":
            return ca.cos(args[0])
        raise ValueError(f"unknown function {e.func}")
    if isinstance(e, ex.Index):
        base = build(e.base, kin)
        if len(e.indices) == 2:
            return base[e.indices[0], e.indices[1]]
        if base.shape[1] > 1 and base.shape[0] > 1:   # a matrix indexed once: its row
            return base[e.indices[0], :].T
        return base[e.indices[0]]
    if isinstance(e, ex.Neg):
        return -build(e.arg, kin)
    if isinstance(e, ex.BinOp):
        a, b = build(e.lhs, kin), build(e.rhs, kin)
        return {"+": lambda: a + b, "-": lambda: a - b, "*": lambda: a * b, "/": lambda: a / b}[e.op]()
    raise ValueError(f"unsupported expression {e!r}")


def lower(task: S.Expression, ctx: LoweringContext) -> Rows:
    c = task.constraint
    kin = ctx.kin
    lhs = build(c.lhs, kin)
    if c.op == "in":
        e = lhs
        lo = kin.at_zero(build(c.lo, kin)) * ca.DM.ones(e.shape[0], 1)
        hi = kin.at_zero(build(c.hi, kin)) * ca.DM.ones(e.shape[0], 1)
    else:
        e = lhs - build(c.rhs, kin)
        lo = hi = ca.DM.zeros(e.shape[0], 1)
    m = e.shape[0]
    J = kin.jacobian(e)
    e0 = kin.at_zero(e)
    names = [f"{task.label}[{i}]" for i in range(m)]
    if ctx.mode == "velocity":
        K = task.gain
        lo_r, hi_r = K * (lo - e0), K * (hi - e0)
    else:
        kp, kd = ctx.gains(task)
        edot = J @ ctx.v
        bias = kin.bias_acceleration(e, ctx.v)
        lo_r = kp * (lo - e0) - kd * edot - bias
        hi_r = kp * (hi - e0) - kd * edot - bias
    inf = ca.DM.inf(m, 1)
    if c.op == "==":
        return Rows(ctx.on_v(J), hi_r, hi_r, True, names)
    if c.op == "<=":
        return Rows(ctx.on_v(J), -inf, hi_r, False, names)
    if c.op == ">=":
        return Rows(ctx.on_v(J), lo_r, inf, False, names)
    return Rows(ctx.on_v(J), lo_r, hi_r, False, names)
