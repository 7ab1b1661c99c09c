"""Minimise tangential contact forces and contact moments (Righetti et al.; thesis §3.5.2).

Per contact, with its total force F (= Σ f_i over corner forces) and its moment about the contact
frame origin Mo (= Σ (p_i − p) × f_i), world frame: rows t1ᵀF = 0, t2ᵀF = 0, Mo = 0 (weighted in its level).
"""
from __future__ import annotations

import casadi as ca

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.ForceRegularization


def lower(task: S.ForceRegularization, ctx: LoweringContext) -> Rows:
    rows, names = [], []
    for name in task.contacts:
        _, _, R, _ = ctx.contact_terms(name)
        total, moment = ctx.contact_wrench(name)
        rows += [R[:, 0].T @ total, R[:, 1].T @ total, moment]
        names += [f"{task.label}[{name}:{a}]" for a in ("ft1", "ft2", "mx", "my", "mz")]
    A = ca.vertcat(*rows)
    z = ca.SX.zeros(A.shape[0], 1)
    return Rows(A, z, z, True, names)
