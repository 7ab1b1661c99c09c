"""Contact forces inside the linearised friction cone (thesis eq. 3.1c).

For each corner force f (world frame), with the contact normal n and tangents t1, t2
(columns of the contact rotation R; for a point contact its given surface normal and two
constant tangents), ``faces`` half-planes at angles θ_j = 2πj/faces:

    (cos θ_j t1 + sin θ_j t2)ᵀ f − μ' nᵀ f ≤ 0,     nᵀ f ≥ f_min,

μ' = μ cos(π/faces) for the inscribed pyramid (the default: its edges lie on the cone, so no
admitted force has ‖f_t‖ > μ f_n) or μ' = μ for the circumscribed one (faces tangent to the cone).
With 4 faces this is the pyramid |t1ᵀf| ≤ μ' nᵀf, |t2ᵀf| ≤ μ' nᵀf.

A contact held as one wrench (:func:`~lexstack.compiler.lowering.wrench_contact`) gets instead
the faces C w ≤ 0 of the cone of wrenches those corner forces make (contact frame,
:mod:`lexstack.compiler.wrench_cone`): the same set, in fewer rows and variables.
"""
from __future__ import annotations

import math

import casadi as ca

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows
from ..wrench_cone import wrench_cone

#: the spec node this family lowers
TASK = S.FrictionCone


def lower(task: S.FrictionCone, ctx: LoweringContext) -> Rows:
    rows, lb, ub, names = [], [], [], []
    for name in task.contacts:
        info = ctx.contacts[name]
        mu = task.pyramid_mu(info.mu)
        if info.wrench:
            _, _, R, _ = ctx.contact_terms(name)
            # the faces of the cone its corner forces would make, on the wrench in the contact frame
            C = ca.DM(wrench_cone(info.corners, mu, task.faces))
            F, Mo = ctx.contact_wrench(name)
            rows.append(C[:, :3] @ (R.T @ F) + C[:, 3:] @ (R.T @ Mo))
            m = C.shape[0]
            lb += [-ca.inf] * m
            ub += [0.0] * m
            names += [f"{task.label}[{name}:cone{j}]" for j in range(m)]
            continue
        t1, t2, n = ctx.contact_axes(name)
        F = ctx.forces(name)
        for k in range(len(info.corners)):
            Fk = F[3 * k: 3 * k + 3, :]
            for j in range(task.faces):
                th = 2 * math.pi * j / task.faces
                d = math.cos(th) * t1 + math.sin(th) * t2
                rows.append((d - mu * n).T @ Fk)
                lb.append(-ca.inf)
                ub.append(0.0)
                names.append(f"{task.label}[{name}:{k}:face{j}]")
            rows.append(n.T @ Fk)
            lb.append(info.min_force)
            ub.append(ca.inf)
            names.append(f"{task.label}[{name}:{k}:normal]")
    return Rows(ca.vertcat(*rows), ca.vertcat(*[ca.SX(x) for x in lb]), ca.vertcat(*[ca.SX(x) for x in ub]), False,
                names)
