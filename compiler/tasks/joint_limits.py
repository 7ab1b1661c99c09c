"""Joint position limits.

Continuous and unbounded joints get no rows.

Velocity mode (thesis T1): K (q_min + margin − q) ≤ q̇ ≤ K (q_max − margin − q), K in /s.
Torque mode: bounds on v̇ that stop the joint at its limit within one period dt,
v̇ ∈ [2 (q_min − q − v dt) / dt², 2 (q_max − q − v dt) / dt²] (position-limit
acceleration bounds, Table 3.2 footnote).

Those bounds alone let a joint arrive too fast: 0.46 rad/s at 1.4 mrad from its limit asks
for −210 rad/s² in the next tick, which acceleration or torque limits forbid, so the level is
relaxed. With ``braking`` b (rad/s²) the joint must also stay *viable*: after this tick it can
still stop before the limit decelerating at b. With q' = q + v dt + ½ v̇ dt² and
v' = v + v̇ dt (the discretisation of the one-step bound), the condition v' ≤ sqrt(2 b (q_max − q'))
is, for v' ≥ 0, v'² + b dt v' − 2 b (q_max − q − ½ v dt) ≤ 0, hence

    v̇ ≤ (x_max − v) / dt,   x_max = (−b dt + sqrt(b² dt² + 8 b (q_max − q − ½ v dt))) / 2,

and the mirror image at q_min. From a viable state (v² ≤ 2 b (q_max − q)) v̇ = −b meets both
this bound and the one-step one, so with b at most the acceleration limit the rows stay
feasible together (docs/balance.md, "Joint limits that can always be met"). Past a limit the
viability bound of the far side never crosses the one-step bound of the near side, so
lb ≤ ub in every state. A state that cannot be saved at b any more (past a limit — after a fall,
or by a state estimate's noise around a joint resting on its limit — or arriving too fast) is
asked to brake at b: v̇ ≤ max(bound, −b) and v̇ ≥ min(bound, b), never more than the acceleration
limits and the braking admit.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.JointLimits


def lower(task: S.JointLimits, ctx: LoweringContext) -> Rows:
    lo, hi = ctx.robot.position_limits()
    # joints without limits (continuous, or unbounded in the robot file) get no rows
    idx = [i for i in ctx.joint_indices(task.joints) if np.isfinite(lo[i]) or np.isfinite(hi[i])]
    lo = np.asarray(lo)[idx] + task.margin
    hi = np.asarray(hi)[idx] - task.margin
    if not idx:
        return Rows(ca.SX.zeros(0, ctx.n), ca.SX.zeros(0, 1), ca.SX.zeros(0, 1), False, [])
    q = ca.vertcat(*[ctx.joint_position(i) for i in idx])
    names = [f"{task.label}[{ctx.robot.joints[i]}]" for i in idx]
    if ctx.mode == "velocity":
        K = task.gain
        return Rows(ctx.on_v(ctx.select(idx)), K * (ca.DM(lo) - q), K * (ca.DM(hi) - q), False, names)
    v = ca.vertcat(*[ctx.v[ctx.v_index(i)] for i in idx])
    dt = ctx.dt
    lower, upper = 2 * (ca.DM(lo) - q - v * dt) / dt ** 2, 2 * (ca.DM(hi) - q - v * dt) / dt ** 2
    if task.braking is not None:
        b = task.braking

        def fastest_arrival(room):
            # the largest next speed towards a limit `room` away (after this tick's ½ v dt) that
            # can still stop there at b; the root is clipped at 0 for a state already past saving
            return (-b * dt + ca.sqrt(ca.fmax(b * b * dt * dt + 8 * b * room, 0.0))) / 2
        viable_upper = ca.fmin(upper, (fastest_arrival(ca.DM(hi) - q - v * dt / 2) - v) / dt)
        viable_lower = ca.fmax(lower, (-fastest_arrival(q - ca.DM(lo) + v * dt / 2) - v) / dt)
        # inside the range the two never cross; past a limit (a fall, round-off) getting back in
        # one tick can need a speed the far limit cannot stop: the one-step bound of the near
        # limit wins there, so a row never has lb > ub (no slack could meet it)
        upper, lower = ca.fmax(viable_upper, lower), ca.fmin(viable_lower, upper)
        # a state that can no longer be saved at b (past a limit, or arriving too fast) is asked to
        # brake at b, not for the impossible: a joint 1 mrad past its limit by a state estimate's
        # noise would otherwise ask for −500 rad/s², and the level would be relaxed as a whole.
        # Viable states already admit −b (module docstring): for them this changes nothing
        upper, lower = ca.fmax(upper, -b), ca.fmin(lower, b)
    return Rows(ctx.on_v(ctx.select(idx)), lower, upper, False, names)
