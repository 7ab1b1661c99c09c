"""Contact forces inside the linearised friction cone (thesis eq. 3.1c).

For each corner force f (world frame), with the contact normal n and tangents t1, t2
(columns of the contact rotation R), ``faces`` half-planes at angles θ_j = 2πj/faces:

    (cos θ_j t1 + sin θ_j t2)ᵀ f − μ nᵀ f ≤ 0,     nᵀ f ≥ f_min.

With 4 faces this is the usual pyramid |t1ᵀf| ≤ μ nᵀf, |t2ᵀf| ≤ μ nᵀf.
"""
from __future__ import annotations

import math

import casadi as ca

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.FrictionCone


def lower(task: S.FrictionCone, ctx: LoweringContext) -> Rows:
    rows, lb, ub, names = [], [], [], []
    for name in task.contacts:
        info = ctx.contacts[name]
        _, _, R, _ = ctx.contact_terms(name)
        t1, t2, n = R[:, 0], R[:, 1], R[:, 2]
        F = ctx.forces(name)
        for k in range(len(info.corners)):
            Fk = F[3 * k: 3 * k + 3, :]
            for j in range(task.faces):
                th = 2 * math.pi * j / task.faces
                d = math.cos(th) * t1 + math.sin(th) * t2
                rows.append((d - info.mu * n).T @ Fk)
                lb.append(-ca.inf)
                ub.append(0.0)
                names.append(f"{task.label}[{name}:{k}:face{j}]")
            rows.append(n.T @ Fk)
            lb.append(info.min_force)
            ub.append(ca.inf)
            names.append(f"{task.label}[{name}:{k}:normal]")
    return Rows(ca.vertcat(*rows), ca.vertcat(*[ca.SX(x) for x in lb]), ca.vertcat(*[ca.SX(x) for x in ub]), False,
                names)
