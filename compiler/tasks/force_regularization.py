"""Minimise tangential contact forces and contact moments (Righetti et al.; thesis §3.5.2).

Per contact, with the total force F = Σ f_i and moment about the contact frame origin
Mo = Σ (p_i − p) × f_i (world frame): rows t1ᵀF = 0, t2ᵀF = 0, Mo = 0 (weighted in its level).
"""
from __future__ import annotations

import casadi as ca

from lexstack.dsl import spec as S

from ..kinematics import skew
from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.ForceRegularization


def lower(task: S.ForceRegularization, ctx: LoweringContext) -> Rows:
    rows, names = [], []
    for name in task.contacts:
        info = ctx.contacts[name]
        _, _, R, p = ctx.contact_terms(name)
        F = ctx.forces(name)
        total = ca.SX.zeros(3, ctx.n)
        moment = ca.SX.zeros(3, ctx.n)
        for k, c in enumerate(info.corners):
            Fk = F[3 * k: 3 * k + 3, :]
            r = R @ ca.DM(c.reshape(3, 1))
            total += Fk
            moment += skew(r) @ Fk
        rows += [R[:, 0].T @ total, R[:, 1].T @ total, moment]
        names += [f"{task.label}[{name}:{a}]" for a in ("ft1", "ft2", "mx", "my", "mz")]
    A = ca.vertcat(*rows)
    z = ca.SX.zeros(A.shape[0], 1)
    return Rows(A, z, z, True, names)
