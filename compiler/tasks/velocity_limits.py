"""Joint velocity limits |v_j| ≤ scale · v_max,j (or a uniform ``max``).

Velocity mode: bounds on the command. Torque mode: v̇ ∈ [(−v_max − v)/T, (v_max − v)/T], T the
``horizon`` (default the period dt). T = dt keeps the velocity within bounds after one period but
may ask for the whole gap in one tick: a joint that arrives at speed then needs a deceleration
that a torque rate limit above it cannot give at once, and the level is relaxed. With T > dt the
velocity approaches its limit exponentially (time constant T), and the acceleration the rows ask
for falls smoothly to zero: it changes by at most |v̇|·dt/T a tick. From a state within the limits
the velocity after the tick, v + v̇ dt ≤ v + (v_max − v) dt/T, stays within them for T ≥ dt.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.VelocityLimits


def lower(task: S.VelocityLimits, ctx: LoweringContext) -> Rows:
    idx = ctx.joint_indices(task.joints)
    vmax = (np.full(len(idx), task.max) if task.max is not None else ctx.robot.velocity_limits()[idx]) * task.scale
    names = [f"{task.label}[{ctx.robot.joints[i]}]" for i in idx]
    A = ctx.on_v(ctx.select(idx))
    if ctx.mode == "velocity":
        return Rows(A, ca.SX(ca.DM(-vmax)), ca.SX(ca.DM(vmax)), False, names)
    v = ca.vertcat(*[ctx.v[ctx.v_index(i)] for i in idx])
    horizon = task.horizon if task.horizon is not None else ctx.dt
    return Rows(A, (ca.DM(-vmax) - v) / horizon, (ca.DM(vmax) - v) / horizon, False, names)
