"""Velocity damper per skin cell (thesis eq. 2.8–2.10, §2.4.4.1).

For cell i at c_i(q) with outward normal n_i(q) (world frame) reading distance d_i:

    n_iᵀ J_i(q) q̇ ≤ K (d_i − d_min)

i.e. the cell may approach the obstacle seen along its normal at most at the rate
that makes d_i − d_min decay like e^{−K t}. In the thesis' notation the distance
gradient is ∂d_i/∂q = −n_iᵀ J_i (n there points from the obstacle to the cell),
so this is −∂d_i/∂q q̇ ≤ K (d_i − d_min). A cell that sees nothing (distance +inf,
or not less than its range) gives an inactive row (ub = +inf).

Moving obstacles (``obstacle_speed`` > 0): the reading changes by the robot's motion,
−n_iᵀ J_i q̇, and by the obstacle's own, ḋ_obs,i. Asking the total rate to obey the
damper, −n_iᵀ J_i q̇ + ḋ_obs,i ≥ −K (d_i − d_min), gives

    n_iᵀ J_i q̇ ≤ K (d_i − d_min) + ḋ_obs,i

with ḋ_obs,i ≤ 0 estimated each tick from successive readings (records.ObstacleApproach):
an obstacle that approaches makes the bound negative, and the cell backs away at its
speed. A receding obstacle does not loosen the row (the estimate is clipped at 0).
"""
from __future__ import annotations

import casadi as ca

from lexstack.dsl import spec as S

from .. import records as R
from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.VelocityDamper
#: logged per tick as damper_rate (nᵀJq̇) and damper_bound, summarised as damper_max_violation_mps
MONITOR = "damper"
#: its rows hold the robot back from an obstacle (watched by a planned reference's stall monitor)
DAMPER = True


def cell_point_and_normal(ctx: LoweringContext, cell):
    """World position (3×1, m) and outward unit normal (3×1) of a cell as functions of q ⊕ increments."""
    pose = ctx.kin.frame_pose(cell.link)
    p = pose.point(cell.position)
    n = pose.R @ ca.DM(list(cell.normal))
    return p, n


def lower(task: S.VelocityDamper, ctx: LoweringContext) -> Rows:
    rows_A, ub, names = [], [], []
    for group in task.sensors:
        cells = ctx.cells[group]
        d = ctx.readings(group)
        approach = None
        if task.obstacle_speed > 0:
            record = R.ObstacleApproach(group, tuple((c.link, tuple(c.position), tuple(c.normal), c.range)
                                                     for c in cells), task.obstacle_speed, ctx.dt,
                                        cells[0].noise_band if cells else 0.0, cells[0].margin if cells else 0.0)
            approach = ctx.param(f"approach_{group}", len(cells), 1, record,
                                 f"rate at which the obstacle each cell of {group} sees approaches by its own "
                                 f"motion [m/s], <= 0")
        for cell in cells:
            p, n = cell_point_and_normal(ctx, cell)
            J = ctx.kin.jacobian(p)                      # 3 × nv
            n0 = ctx.kin.at_zero(n)
            rows_A.append(n0.T @ J)
            di = d[cell.index]
            bound = task.gain * (di - task.d_min)
            if approach is not None:
                bound = bound + approach[cell.index]
            ub.append(ca.if_else(di < cell.range, bound, ca.inf))
            names.append(f"{task.label}[{group}:{cell.index}]")
    A = ca.vertcat(*rows_A)
    m = A.shape[0]
    return Rows(ctx.on_v(A), ca.SX(ca.DM.inf(m, 1) * -1), ca.vertcat(*ub), False, names)
