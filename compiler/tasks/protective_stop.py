"""Stop-and-wait (a protective stop): while any reading of the sensors is below ``distance``,
every joint velocity is 0; otherwise the joint speeds are bounded by their limits.

    −s ω_max ≤ q̇ ≤ s ω_max,   s = 0 if S < distance else 1,

with S the smallest reading (:meth:`LoweringContext.separation`). The rows are always
feasible (q̇ = 0 meets them). The robot resumes the tick the readings clear.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.ProtectiveStop


def joint_speed_limits(ctx: LoweringContext, uniform: float | None) -> np.ndarray:
    """ω_max per actuated joint [rad/s]: ``uniform`` if given, else the model's velocity limits."""
    n = ctx.robot.n_actuated
    return np.full(n, uniform) if uniform is not None else ctx.robot.velocity_limits()


def scaled_speed_rows(task, ctx: LoweringContext, scale: ca.SX) -> Rows:
    """−scale ω_max ≤ q̇ ≤ scale ω_max on every actuated joint."""
    vmax = ca.DM(joint_speed_limits(ctx, task.joint_speed))
    idx = list(range(ctx.robot.n_actuated))
    names = [f"{task.label}[{ctx.robot.joints[i]}]" for i in idx]
    return Rows(ctx.on_v(ctx.select(idx)), -scale * vmax, scale * vmax, False, names)


def lower(task: S.ProtectiveStop, ctx: LoweringContext) -> Rows:
    stopped = ctx.separation(task.sensors) < task.distance
    return scaled_speed_rows(task, ctx, ca.if_else(stopped, 0.0, 1.0))
