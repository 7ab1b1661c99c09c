"""Torque bounds |τ| ≤ scale · τ_max (torque mode, thesis eq. 3.1a).

With τ eliminated, τ = M_a v̇ + h_a − J_aᵀ f (rows of the actuated joints), so the
rows are  −τ_max − h_a ≤ [M_a, −J_aᵀ] x ≤ τ_max − h_a.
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
    return Rows(A, -tmax - b, tmax - b, False, names)
