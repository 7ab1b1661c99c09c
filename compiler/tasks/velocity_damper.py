"""Velocity damper per skin cell (thesis eq. 2.8–2.10, §2.4.4.1): one row per cell along its
normal, or (``along rays``) one per direction the cell casts a ray along.

For cell i at c_i(q) reading distance d_i, and its outward normal u_i0 — with ``along rays`` each
direction u_ik (world frame) it casts a ray along, the normal and its cone's rays (``rays`` > 1):

    u_ikᵀ J_i(q) q̇ ≤ K (d_i − d_min)

i.e. the cell may approach whatever it sees at most at the rate that makes d_i − d_min decay like
e^{−K t}. In the thesis' notation the distance gradient is ∂d_i/∂q = −n_iᵀ J_i (n there points
from the obstacle to the cell), so the normal's row is −∂d_i/∂q q̇ ≤ K (d_i − d_min). A cell with a
cone reads the nearest return over the cone and cannot tell from which direction it came, so the
bound may be asked along each of the cone's directions: with the normal's row alone, the arm can
slide so that a ray 22.5° off the normal closes in at 6 mm/s while the normal backs away at
1.7 mm/s (the UR5 ring on ur5-test2: perfect readings 17 mm inside d_min). It costs a row per ray
(5,000 for 1,000 cells of 5 rays; the rows of cells that see nothing are dropped before the QP,
but more rows are tight at once and more ticks relax). A cell that sees
nothing (distance +inf, or not less than its range) gives inactive rows (ub = +inf), or with
``unseen_speed`` V rows u_ikᵀ J_i q̇ ≤ V: whatever it may have coming that it cannot see yet (beyond
its range, behind its lag, lost to noise) is met at no more than V.

Moving obstacles (``obstacle_speed`` > 0): the reading changes by the robot's motion,
−u_ikᵀ J_i q̇, and by the obstacle's own, ḋ_obs,i. Asking the total rate to obey the
damper, −u_ikᵀ J_i q̇ + ḋ_obs,i ≥ −K (d_i − d_min), gives

    u_ikᵀ J_i q̇ ≤ K (d_i − d_min) + ḋ_obs,i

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


def cell_point_and_directions(ctx: LoweringContext, cell):
    """World position (3×1, m) of a cell as a function of q ⊕ increments, and the unit directions it
    looks along (k×3, world frame, at q itself) — its outward normal first, then its cone's rays:
    the link's rotation at q times the directions in the link frame (one substitution per cell)."""
    pose = ctx.kin.frame_pose(cell.link)
    p = pose.point(cell.position)
    directions = ca.DM([list(u) for u in cell.ray_directions()])      # k × 3, link frame
    return p, directions @ ctx.kin.at_zero(pose.R).T


def _directions(task: S.VelocityDamper, directions: ca.DM) -> ca.DM:
    """The directions the task bounds: the normal (the first) alone, or every one (``along rays``)."""
    return directions if task.along == "rays" else directions[0, :]


def lower(task: S.VelocityDamper, ctx: LoweringContext) -> Rows:
    rows_A, ub, names = [], [], []
    unseen = ca.inf if task.unseen_speed is None else task.unseen_speed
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
            p, directions = cell_point_and_directions(ctx, cell)
            directions = _directions(task, directions)
            J = ctx.kin.jacobian(p)                      # 3 × nv
            di = d[cell.index]
            bound = task.gain * (di - task.d_min)
            if approach is not None:
                bound = bound + approach[cell.index]
            bound = ca.if_else(di < cell.range, bound, unseen)
            rows_A.append(directions @ J)                # k × nv: each direction's approach rate
            for k in range(directions.shape[0]):
                ub.append(bound)
                names.append(f"{task.label}[{group}:{cell.index}]" if k == 0
                             else f"{task.label}[{group}:{cell.index} ray {k}]")
    A = ca.vertcat(*rows_A)
    m = A.shape[0]
    return Rows(ctx.on_v(A), ca.SX(ca.DM.inf(m, 1) * -1), ca.vertcat(*ub), False, names)
