"""Velocity damper between two bodies (thesis eq. 2.10 with a geometric distance).

Each body is a sphere on a link: centre p_a = T_a(q) at, radius r_a (world frame). With
Δ = p_a − p_b, the surfaces are d = |Δ| − r_a − r_b apart and n = Δ/|Δ|; the distance
changes at ḋ = nᵀ (J_a − J_b) q̇ (J: world-frame point Jacobians), and the row

    −nᵀ (J_a − J_b) q̇ ≤ K (d − d_min)

lets d − d_min decay at most like e^{−K t}. Beyond ``influence`` the row is inactive
(ub = +inf). Self-collision avoidance between two links, or avoidance of a scene object
when the second link is fixed in the world (``world``).
"""
from __future__ import annotations

import casadi as ca

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.DistanceDamper
#: logged per tick as distance_rate (−ḋ) and distance_bound, summarised as distance_max_violation_mps
MONITOR = "distance"
#: its rows hold the robot back from an obstacle (watched by a planned reference's stall monitor)
DAMPER = True


def GAUGE(task: S.DistanceDamper) -> tuple[str, str, float, float]:
    """The distance its row keeps, read back from the row's bound: d = ub / K + d_min [m] (within
    ``influence``; beyond it the bound is infinite and the distance only known to be larger)."""
    return ("distance", "m", 1.0 / task.gain, task.d_min)


def lower(task: S.DistanceDamper, ctx: LoweringContext) -> Rows:
    kin = ctx.kin
    pa = kin.frame_pose(task.link).point(task.at)
    pb = kin.frame_pose(task.other).point(task.other_at)
    delta = kin.at_zero(pa - pb)
    length = ca.sqrt(ca.sumsqr(delta))
    n = delta / ca.fmax(length, 1e-9)
    d = length - task.radius - task.other_radius
    A = -n.T @ (kin.jacobian(pa) - kin.jacobian(pb))
    bound = task.gain * (d - task.d_min)
    ub = bound if task.influence is None else ca.if_else(d < task.influence, bound, ca.inf)
    return Rows(ctx.on_v(A), ca.SX(-ca.inf), ca.SX(ub), False, [f"{task.label}[{task.link}:{task.other}]"])
