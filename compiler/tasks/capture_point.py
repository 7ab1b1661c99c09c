"""Capture-point balance bounds (thesis eq. 3.2) and their robust form (eqs. 3.3–3.6).

Classic, with ξ = c_xy + ċ_xy/ω, ω = sqrt(g / h_c), the CoM height h_c above the support:

    B (c_xy + α ċ_xy + β) + D v̇ ≤ b,   D = (Δt/ω) B J_com,xy,  β = (Δt/ω) J̇_com,xy v,  α = Δt + 1/ω

where Bx ≤ b is the support polygon (convex hull of the contacts' corners, outward
unit normals, shrunk by ``margin``), recomputed every tick by the runtime.

Robust: only c_xy is uncertain (as in the thesis). Row i becomes

    D_i v̇ + max_{φ∈U} B_i c_xy(φ) ≤ b_i − B_i (α ċ_xy + β).

c(φ) = N(φ)/D(φ) with N = Σ_j m_j (p_j + R_j c_j) and D = Σ_j m_j is a ratio of linear
functions of each link's (m_j, m_j c_j); for a fixed ratio t, max_φ (B_i N − t D) splits
into a sum of per-link maxima over the links' polytope vertices, enumerated at compile
time (eq. 3.6). With t_0 the nominal value and t_{s+1} = t_s + g(t_s)/D_max (lower bounds
of the maximum), the row uses u = t_S + g(t_S)/D_min, an upper bound for any number of
steps; with the thesis' assumption of a known total mass (D_min = D_max) it is exact.
"""
from __future__ import annotations

import itertools

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from ..lowering import LoweringContext, Rows
from ..resolve import uncertain_links

GRAVITY = 9.81
REFINEMENT_STEPS = 3


def polytope_vertices(mass: float, com: np.ndarray, mass_err: float, com_err: float,
                      offsets: tuple = ()) -> tuple[np.ndarray, np.ndarray]:
    """One link's uncertainty polytope as the product of its two factors: the vertex masses
    (1 or 2,) [kg] and the vertex CoMs (k, 3) in the link frame [m]. Its vertices are every
    (mass, mass·CoM) pair."""
    masses = np.array(sorted({mass * (1 - mass_err), mass * (1 + mass_err)}))
    if offsets:
        coms = [com + np.asarray(o) for o in offsets]
    else:
        coms = [com + com_err * np.array(s) for s in itertools.product((-1.0, 1.0), repeat=3)] if com_err > 0 \
            else [com]
    return masses, np.array(coms)


def support_polygon(ctx: LoweringContext, task: S.CapturePoint):
    edges = sum(len(ctx.spec.contact(c).corners) for c in task.support)
    ctx.extras.setdefault("polygons", {})[task.label] = {
        "frames": {c: ctx.spec.contact(c).frame for c in task.support},
        "corners": {c: [list(x) for x in ctx.spec.contact(c).corners] for c in task.support},
        "margin": task.margin}
    B = ctx.param(f"{task.label}_B", edges, 2, f"polygon:{task.label}:B",
                  "support polygon outward unit normals (rows), world xy")
    b = ctx.param(f"{task.label}_b", edges, 1, f"polygon:{task.label}:b",
                  "support polygon offsets [m] (+inf for unused rows)")
    z = ctx.param(f"{task.label}_z", 1, 1, f"polygon:{task.label}:z", "height of the support plane, world, m")
    return B, b, z


def lower(task: S.CapturePoint, ctx: LoweringContext) -> Rows:
    B, b, z = support_polygon(ctx, task)
    c, J, dJv = ctx.com_terms()
    dt = task.horizon if task.horizon is not None else ctx.dt
    omega = ca.sqrt(GRAVITY / ca.fmax(c[2] - z, 1e-3))
    alpha = dt + 1 / omega
    cdot = J @ ctx.v
    D = (dt / omega) * (B @ J[:2, :])
    beta = (dt / omega) * dJv[:2]
    E = B.shape[0]
    names = [f"{task.label}[edge{i}]" for i in range(E)]
    if not task.robust:
        ub = b - B @ (c[:2] + alpha * cdot[:2] + beta)
        return Rows(ctx.on_v(D), -ca.DM.inf(E, 1), ub, False, names)
    worst = robust_com_bound(ctx, task, B, c)
    ub = b - B @ (alpha * cdot[:2] + beta) - worst
    return Rows(ctx.on_v(D), -ca.DM.inf(E, 1), ub, False, names)


def robust_com_bound(ctx: LoweringContext, task: S.CapturePoint, B: ca.SX, c_nominal: ca.SX) -> ca.SX:
    """Per row i an upper bound of max over the polytopes of B_i c_xy(φ) (E×1)."""
    model = ctx.robot.model
    covered = uncertain_links(ctx.spec, ctx.robot)
    from ..resolve import moving_links
    link_joint = moving_links(ctx.robot)
    polys = {p.name: p for p in ctx.spec.uncertainties}
    uncertain: list[tuple[int, object]] = []
    for pname in task.robust:
        for link in covered[pname]:
            uncertain.append((link_joint[link], polys[pname]))
    uncertain_ids = {j for j, _ in uncertain}
    L = len(uncertain)
    lab = task.label
    ctx.extras.setdefault("robust", {})[lab] = [j for j, _ in uncertain]
    P = ctx.param(f"{lab}_links_p", 3, L, f"links:{lab}:p", "positions of the uncertain links' joint frames, world, m")
    R = ctx.param(f"{lab}_links_R", 3, 3 * L, f"links:{lab}:R",
                  "rotations of the uncertain links' joint frames (3×3 blocks)")
    Np = ctx.param(f"{lab}_certain_N", 3, 1, f"links:{lab}:certain_N",
                   "Σ m_j c_j (world) over links without uncertainty [kg m]")
    D0 = float(sum(model.inertias[j].mass for j in range(1, model.njoints) if j not in uncertain_ids))
    # vertices per uncertain link (compile time)
    verts = []
    for j, poly in uncertain:
        inertia = model.inertias[j]
        verts.append(polytope_vertices(inertia.mass, np.asarray(inertia.lever), poly.mass, poly.com, poly.vertices))
    D_min = D0 + sum(ms.min() for ms, _ in verts)
    D_max = D0 + sum(ms.max() for ms, _ in verts)
    E = B.shape[0]
    out = []
    for i in range(E):
        Bi = ca.vertcat(B[i, 0], B[i, 1], 0)  # 3×1
        # the contribution of link j at vertex (m, m c) is m (Bi·p_j + Bi·R_j c − t); m > 0, so its
        # maximum over the vertices is max over the vertex masses of m (Bi·p_j − t + h_j) with
        # h_j = max over the vertex CoMs of (R_jᵀ Bi)·c — which does not depend on t
        terms = []
        for li, (ms, cs) in enumerate(verts):
            BR = R[:, 3 * li: 3 * li + 3].T @ Bi           # Bi expressed in the link frame
            h = ca.mmax(ca.vertcat(*[ca.dot(BR, ca.DM(ck)) for ck in cs]))
            terms.append((ca.dot(Bi, P[:, li]) + h, ms))
        N0 = ca.dot(Bi, Np)
        t = ca.dot(Bi, c_nominal)

        def g(tv):
            total = N0 - tv * D0
            for a, ms in terms:
                s = a - tv
                total += ca.fmax(float(ms[0]) * s, float(ms[-1]) * s)
            return total

        for _ in range(REFINEMENT_STEPS):
            t = t + ca.fmax(g(t), 0) / D_max
        out.append(t + ca.fmax(g(t), 0) / D_min)
    return ca.vertcat(*out)
