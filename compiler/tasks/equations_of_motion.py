"""Equations of motion and rigid contacts (thesis eq. 3.1), to be declared in a hard level.

With x = (v̇, f) and the forces f of the active contacts (per contact its wrench, or its
corner forces, world frame; see :class:`~lexstack.compiler.lowering.ContactInfo`):

    M v̇ + h = Sᵀ τ + J_cᵀ f      (J_cᵀ f = J_6ᵀ (F, Mo) per contact: total force, moment about its frame)

The floating-base rows (no actuator) are kept as equalities; the actuated rows
define τ = M_a v̇ + h_a − J_c,aᵀ f, which is eliminated (see :func:`torque_map`).
Each contact frame has zero acceleration: J_6 v̇ + J̇_6 v = 0 (6 rows per contact;
the four corners of a rigid sole move together, so 6 rows are enough and avoid
the rank-deficient 12). With the contact's ``kp``/``kd`` the right-hand side also
pulls the frame back to its pose at start, −kp e − kd J_6 v (e: position and
rotation-vector error, world frame), which stops acceleration-level drift.
"""
from __future__ import annotations

import casadi as ca

from lexstack.dsl import spec as S

from ..kinematics import log3
from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.EquationsOfMotion


def contact_force_map(ctx: LoweringContext) -> ca.SX:
    """J_cᵀ f as an (nv × n) matrix acting on x: per contact J_6ᵀ (F, Mo), its frame's
    world-aligned Jacobian times its total force and its moment about the frame origin (for corner
    forces the same as Σ J_iᵀ f_i over the corners' Jacobians)."""
    nv = ctx.nv
    total = ca.SX.zeros(nv, ctx.n)
    for name in ctx.contacts:
        J6, _, _, _ = ctx.contact_terms(name)
        F, Mo = ctx.contact_wrench(name)
        total += J6[:3, :].T @ F + J6[3:, :].T @ Mo
    return total


def torque_map(ctx: LoweringContext) -> tuple[ca.SX, ca.SX]:
    """(A, b) with τ = A x + b for the actuated joints."""
    M, h = ctx.model_M(), ctx.model_h()
    base = ctx.robot.base_nv
    A = ctx.on_v(M[base:, :]) - contact_force_map(ctx)[base:, :]
    return A, h[base:]


def lower(task: S.EquationsOfMotion, ctx: LoweringContext) -> Rows:
    blocks, rhs, names = [], [], []
    base = ctx.robot.base_nv
    if base:
        M, h = ctx.model_M(), ctx.model_h()
        blocks.append(ctx.on_v(M[:base, :]) - contact_force_map(ctx)[:base, :])
        rhs.append(-h[:base])
        names += [f"{task.label}[base:{i}]" for i in range(base)]
    for name in task.contacts:
        J6, dJv, R, p = ctx.contact_terms(name)
        c = ctx.spec.contact(name)
        blocks.append(ctx.on_v(J6))
        target = -dJv
        if c.kd > 0:
            target = target - c.kd * (J6 @ ctx.v)
        if c.kp > 0:
            p0, R0 = ctx.contact_pose_at_start(name)
            target = target - c.kp * ca.vertcat(p - p0, log3(R @ R0.T))
        rhs.append(target)
        names += [f"{task.label}[{name}:{a}]" for a in ("x", "y", "z", "rx", "ry", "rz")]
    if not blocks:
        # fixed base without contacts: the dynamics only define τ; nothing to constrain
        return Rows(ca.SX.zeros(0, ctx.n), ca.SX.zeros(0, 1), ca.SX.zeros(0, 1), True, [])
    b = ca.vertcat(*rhs)
    return Rows(ca.vertcat(*blocks), b, b, True, names)
