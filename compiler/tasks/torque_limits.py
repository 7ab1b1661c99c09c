"""Torque bounds |τ| ≤ scale · τ_max (torque mode, thesis eq. 3.1a).

With τ eliminated, τ = M_a v̇ + h_a − J_aᵀ f (rows of the actuated joints), so the
rows are  −τ_max − h_a ≤ [M_a, −J_aᵀ] x ≤ τ_max − h_a.

A robot that adds its own gravity torques (a Franka: the driver sends τ − g(q)) checks the
command it receives, not τ: ``gravity excluded`` bounds τ − g(q) instead, with the same rows and
the bounds moved by g_a, and ``both`` keeps the two sets (near a limit the gravity torques can
take either one past the other by up to |g_a|).
"""
from __future__ import annotations

import casadi as ca

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows
from .equations_of_motion import torque_map

#: the spec node this family lowers
TASK = S.TorqueLimits


def lower(task: S.TorqueLimits, ctx: LoweringContext) -> Rows:
    A, b = torque_map(ctx)           # τ = A x + b
    tmax = ca.DM(ctx.robot.effort_limits() * task.scale)
    names = [f"{task.label}[{j}]" for j in ctx.robot.joints]
    if task.gravity == "included":
        return Rows(A, -tmax - b, tmax - b, False, names)
    g = ctx.model_g()[ctx.robot.base_nv:]
    # τ − g = A x + b − g
    without = Rows(A, -tmax - b + g, tmax - b + g, False, [f"{task.label}[{j} without gravity]"
                                                            for j in ctx.robot.joints])
    if task.gravity == "excluded":
        return without
    return Rows(ca.vertcat(A, A), ca.vertcat(-tmax - b, without.lb), ca.vertcat(tmax - b, without.ub), False,
                names + without.names)
