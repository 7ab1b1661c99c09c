"""Minimise tangential contact forces and contact moments (Righetti et al.; thesis §3.5.2).

Per contact, with its total force F (= Σ f_i over corner forces) and its moment about the contact
frame origin Mo (= Σ (p_i − p) × f_i), world frame: rows t1ᵀF = 0, t2ᵀF = 0, Mo = 0 (weighted in its level);
a point contact has the two tangential rows only.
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
        t1, t2, _ = ctx.contact_axes(name)
        total, moment = ctx.contact_wrench(name)
        if ctx.contacts[name].point:                 # a point holds no moment: its tangential force only
            rows += [t1.T @ total, t2.T @ total]
            names += [f"{task.label}[{name}:{a}]" for a in ("ft1", "ft2")]
            continue
        rows += [t1.T @ total, t2.T @ total, moment]
        names += [f"{task.label}[{name}:{a}]" for a in ("ft1", "ft2", "mx", "my", "mz")]
    A = ca.vertcat(*rows)
    z = ca.SX.zeros(A.shape[0], 1)
    return Rows(A, z, z, True, names)
