"""Speed and separation monitoring in the spirit of ISO/TS 15066 (clause 5.5.4).

The protective separation distance for a robot moving at v_r towards a person moving at v_h is

    S_p(v_r) = v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + C + Z

(the person's motion while the robot reacts and stops, the robot's motion while it reacts, its
stopping distance at constant deceleration, the intrusion distance, the position uncertainties).
With S the measured separation (the smallest reading, :meth:`LoweringContext.separation`), the
largest admissible speed is v_allowed = (S − v_h (T_r + T_s) − C − Z) / (T_r + T_s / 2), and every
joint's speed is scaled by s = clip(v_allowed / robot_speed, 0, 1):

    −s ω_max ≤ q̇ ≤ s ω_max.

``robot_speed`` is the robot's speed at full joint speed (the nominal v_r). The rows are always
feasible (q̇ = 0 meets them).
"""
from __future__ import annotations

import casadi as ca

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows
from .protective_stop import scaled_speed_rows

#: the spec node this family lowers
TASK = S.SpeedSeparation


def allowed_speed(task: S.SpeedSeparation, separation):
    """v_allowed [m/s] for a separation S [m] (may be negative: then the robot must stand still)."""
    reserve = task.human_speed * (task.reaction + task.stopping) + task.intrusion + task.uncertainty
    return (separation - reserve) / (task.reaction + task.stopping / 2)


def lower(task: S.SpeedSeparation, ctx: LoweringContext) -> Rows:
    v = allowed_speed(task, ctx.separation(task.sensors))
    return scaled_speed_rows(task, ctx, ca.fmin(1.0, ca.fmax(0.0, v / task.robot_speed)))
