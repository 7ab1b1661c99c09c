"""Capture-point balance bounds (thesis eq. 3.2) and their robust form (eqs. 3.3–3.6).

Classic, with ξ = c_xy + ċ_xy/ω, ω = sqrt(g / h_c), the CoM height h_c above the support:

    B (c_xy + α ċ_xy + β) + D v̇ ≤ b,   D = (Δt/ω) B J_com,xy,  β = (Δt/ω) J̇_com,xy v,  α = Δt + 1/ω

where Bx ≤ b is the support polygon (convex hull of the contacts' corners, outward
unit normals, shrunk by ``margin``), recomputed every tick by the runtime.

Robust: only c_xy is uncertain (as in the thesis). Row i becomes

    D_i v̇ + max_{φ∈U} B_i c_xy(φ) ≤ b_i − B_i (α ċ_xy + β).

c(φ) = N(φ)/D(φ) with N = Σ_j m_j (p_j + R_j c_j) and D = Σ_j m_j is a ratio of linear
functions of each link's (m_j, m_j c_j); for a fixed ratio t, max_φ (B_i N − t D) splits
into a sum of per-link maxima over the links' polytope vertices (eq. 3.6). With t_0 the
nominal value and t_{s+1} = t_s + g(t_s)/D_max (lower bounds of the maximum), the row
uses u = t_S + g(t_S)/D_min, an upper bound for any number of steps; it equals the
maximum when the total mass is known (D_min = D_max, the thesis' assumption, here: no
mass uncertainty).

The polytopes are centred on the controller's own model: the links' masses and CoMs
enter as tick parameters filled from the model that also gives M, h and the CoM (never
from the robot the stack was compiled with); only the polytopes' shapes are compiled in.
"""
from __future__ import annotations

import itertools

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from .. import records as R
from ..lowering import LoweringContext, LoweringError, Rows
from ..resolve import uncertain_links

#: the spec node this family lowers
TASK = S.CapturePoint
#: the edge rows (in metres of capture point) are logged per tick as capture_point_rate and
#: capture_point_bound and summarised as capture_point_max_violation_m and
#: capture_point_violated_ticks: a command that relaxes the balance level shows there
MONITOR = "capture_point"
MONITOR_UNIT = "m"


def MONITOR_ROWS(row_name: str) -> bool:
    """The edge rows; not the ``terms all`` step rows on v̇ (rad/s², another unit)."""
    return "[edge" in row_name

GRAVITY = 9.81
REFINEMENT_STEPS = 3
#: ``terms all``: how much each component of v̇ may change per tick unless the spec says [rad/s², m/s²]
DEFAULT_ACCEL_STEP = 30.0
#: fixed-point steps of the chance bound (it contracts by ~0.1 per step on a humanoid)
CHANCE_ITERATIONS = 4


def com_offsets(poly: S.Polytope) -> np.ndarray:
    """The vertices of one link's CoM polytope as offsets from the CoM the controller believes,
    link frame, (k, 3) [m]: the explicit ``vertices``, the 8 corners of the ±``com`` box, or the
    origin alone. They do not depend on any model, so they are compile-time constants."""
    if poly.vertices:
        return np.asarray(poly.vertices, dtype=float).reshape(-1, 3)
    if poly.com > 0:
        return poly.com * np.array(list(itertools.product((-1.0, 1.0), repeat=3)))
    return np.zeros((1, 3))


def support_polygon(ctx: LoweringContext, task: S.CapturePoint):
    """(B (E×2), b (E), z (1)) of the support polygon, filled each tick (one row per corner at most)."""
    edges = sum(len(ctx.spec.contact(c).corners) for c in task.support)
    frames = tuple(ctx.spec.contact(c).frame for c in task.support)
    corners = tuple(tuple(tuple(float(v) for v in x) for x in ctx.spec.contact(c).corners) for c in task.support)

    def polygon(what: str) -> R.SupportPolygon:
        return R.SupportPolygon(task.label, frames, corners, task.margin, edges, what)
    B = ctx.param(f"{task.label}_B", edges, 2, polygon("B"), "support polygon outward unit normals (rows), world xy")
    b = ctx.param(f"{task.label}_b", edges, 1, polygon("b"), "support polygon offsets [m] (+inf for unused rows)")
    z = ctx.param(f"{task.label}_z", 1, 1, polygon("z"), "height of the support plane, world, m")
    return B, b, z


def lower(task: S.CapturePoint, ctx: LoweringContext) -> Rows:
    B, b, z = support_polygon(ctx, task)
    c, J, dJv = ctx.com_terms()
    dt = task.horizon if task.horizon is not None else ctx.dt
    E = B.shape[0]
    names = [f"{task.label}[edge{i}]" for i in range(E)]
    if (task.robust or task.chance) and task.terms != "position":
        return robust_capture_point_rows(task, ctx, B, b, z, dt)
    omega = ca.sqrt(GRAVITY / ca.fmax(c[2] - z, 1e-3))
    alpha = dt + 1 / omega
    cdot = J @ ctx.v
    D = (dt / omega) * (B @ J[:2, :])
    beta = (dt / omega) * dJv[:2]
    if task.chance:
        links = UncertainLinkSet(ctx, task, c, polytopes=task.chance)
        likely = ca.vertcat(*[links.chance_bound(ca.vertcat(B[i, 0], B[i, 1], 0), task.risk) for i in range(E)])
        ub = b - B @ (alpha * cdot[:2] + beta) - likely
        return Rows(ctx.on_v(D), -ca.DM.inf(E, 1), ub, False, names)
    if not task.robust:
        ub = b - B @ (c[:2] + alpha * cdot[:2] + beta)
        return Rows(ctx.on_v(D), -ca.DM.inf(E, 1), ub, False, names)
    links = UncertainLinkSet(ctx, task, c)
    worst = ca.vertcat(*[links.bound(ca.vertcat(B[i, 0], B[i, 1], 0)) for i in range(E)])
    ub = b - B @ (alpha * cdot[:2] + beta) - worst
    return Rows(ctx.on_v(D), -ca.DM.inf(E, 1), ub, False, names)


def robust_capture_point_rows(task: S.CapturePoint, ctx: LoweringContext, B, b, z, dt: float) -> Rows:
    """Robust rows over the whole capture point (``terms velocity`` or ``all``), two per edge.

    ω = sqrt(g / (c_z − z)) depends on the uncertain CoM height: with s = 1/ω in [s_lo, s_hi]
    (from the bounds of c_z over the polytopes) the predicted capture point
    ξ = c + (Δt + s) ċ + s Δt (J v̇ + J̇v) is affine in s, so its maximum over s is at one of the
    two ends: each edge gets one row per end. With ``terms all``, J(φ) v̇ = J(φ) w + J(φ)(v̇ − w)
    for w the v̇ of the last solved tick (a tick parameter, 0 after a reset). Per row, the
    v̇-free part B_i (c + k1 ċ + k2 (J̇v + J w))(φ), k1 = Δt + s, k2 = s Δt, is a ratio of functions
    linear in each link's (m_j, m_j c_j) and is bounded like the position (eq. 3.6,
    :meth:`UncertainLinkSet.bound`). The rest, k2 B_i J(φ)(v̇ − w), is at most
    k2 (B_i Ĵ (v̇ − w) + Σ_k γ_k ρ) with γ_k ≥ max_φ |B_i (J(φ) − Ĵ)_k|
    (:meth:`UncertainLinkSet.jacobian_spread`) while |v̇_k − w_k| ≤ ρ (``accel_step``): rows of
    this task too. With ``terms velocity`` (w = 0, no step rows) the v̇ term uses the
    controller's Ĵ.

    With ``chance`` instead of ``robust`` the v̇-free part of each end is the chance bound
    (:meth:`UncertainLinkSet.chance_bound`) at risk/2, so the two ends of an edge together are
    passed with probability ≤ risk; the ω range and the Jacobian reserve stay worst cases over
    the polytopes, which hold with probability 1 since the distribution lives inside them."""
    c, J, _ = ctx.com_terms()
    full = task.terms == "all"
    nv = ctx.nv
    w = (ctx.param(f"{task.label}_dv_last", nv, 1, R.PreviousSolution(0, nv),
                   "v̇ of the last solved tick (0 after a reset) [rad/s^2, m/s^2]") if full else None)
    step = task.accel_step if task.accel_step is not None else DEFAULT_ACCEL_STEP
    links = UncertainLinkSet(ctx, task, c, with_motion=True, dv_reference=w,
                             polytopes=task.chance if task.chance else None)
    cz_hi = links.bound(ca.DM([0, 0, 1]))
    cz_lo = -links.bound(ca.DM([0, 0, -1]))
    E = B.shape[0]
    reserve = step * ca.sum2(links.jacobian_spread()) if full else 0.0
    rows, ubs, names = [], [], []
    for end, cz in (("low", cz_lo), ("high", cz_hi)):
        s = ca.sqrt(ca.fmax(cz - z, 1e-3) / GRAVITY)
        k1, k2 = dt + s, s * dt
        for i in range(E):
            Bi = ca.vertcat(B[i, 0], B[i, 1], 0)
            BJ = B[i, :] @ J[:2, :]
            rows.append(ctx.on_v(k2 * BJ))
            bound = links.chance_bound(Bi, task.risk / 2, k1, k2) if task.chance else links.bound(Bi, k1, k2)
            if full:
                # the row holds k2 B_i Ĵ v̇; the bound has J(φ) w in it, and the step's worst case
                bound = bound - k2 * (BJ @ w) + k2 * reserve
            ubs.append(b[i] - bound)
            names.append(f"{task.label}[edge{i}:omega_{end}]")
    A = ca.vertcat(*rows)
    lb = -ca.DM.inf(2 * E, 1)
    ub = ca.vertcat(*ubs)
    if full:
        A = ca.vertcat(A, ctx.on_v(ca.DM.eye(nv)))
        lb = ca.vertcat(lb, w - step)
        ub = ca.vertcat(ub, w + step)
        names += [f"{task.label}[step dv{k}]" for k in range(nv)]
    return Rows(A, lb, ub, False, names)


class UncertainLinkSet:
    """The links a robust capture-point task covers, centred on the controller's model.

    Every inertial quantity is a tick parameter filled from the model the controller believes
    (the one that also gives M, h and the CoM): the uncertain links' masses ``m_j`` [kg] and CoMs
    ``c_j`` (link frame, m), the certain links' mass ``D0`` [kg]. Only the polytopes' shapes —
    the relative mass bound ``X_j`` and the CoM offsets ``δ_k`` — are compiled in. Link j's
    vertices are ``(m_j (1 ± X_j), c_j + δ_k)``. The links' placements are forward kinematics of
    q inside the compiled function; with ``with_motion`` their velocities and accelerations (at v̇ = 0 or a reference v̇)
    come from the joint Jacobians and their time variation (world, tick parameters).
    """

    def __init__(self, ctx: LoweringContext, task: S.CapturePoint, c_nominal: ca.SX, with_motion: bool = False,
                 polytopes: tuple[str, ...] | None = None, dv_reference: ca.SX | None = None):
        uncertain = uncertain_joints(ctx, task, polytopes if polytopes is not None else task.robust,
                                     "chance" if polytopes is not None else "robust")
        self.L = L = len(uncertain)
        lab = task.label
        joints = tuple(j for j, _ in uncertain)

        def links(what: str) -> R.UncertainLinks:
            return R.UncertainLinks(lab, joints, what)
        poses = [ctx.kin.joint_pose(j) for j in joints]
        self.P = ctx.kin.at_zero(ca.horzcat(*[pose.p for pose in poses]))             # 3×L, world, m
        self.Rot = ctx.kin.at_zero(ca.horzcat(*[pose.R for pose in poses]))           # 3×3L, world from link
        self.m = ctx.param(f"{lab}_links_m", 1, L, links("m"),
                           "masses of the uncertain links in the controller's model [kg]")
        self.c = ctx.param(f"{lab}_links_c", 3, L, links("c"),
                           "CoMs of the uncertain links in the controller's model, link frame, m")
        self.D0 = ctx.param(f"{lab}_certain_m", 1, 1, links("certain_m"),
                            "total mass of the links without uncertainty, controller's model [kg]")
        self.X = ca.DM([[poly.mass for _, poly in uncertain]])                         # 1×L
        self.offsets = [com_offsets(poly) for _, poly in uncertain]                     # per link (k, 3)
        #: per link, the half-width of its CoM box [m], or None for a polytope given by vertices
        self.boxes = [None if poly.vertices else float(poly.com) for _, poly in uncertain]
        self.D_total = self.D0 + ca.sum2(self.m)
        self.D_min = self.D0 + ca.sum2(self.m * (1 - self.X))
        self.D_max = self.D0 + ca.sum2(self.m * (1 + self.X))
        self.ctx = ctx
        self.c_nominal = c_nominal
        if with_motion:
            self._motion(ctx, joints, dv_reference)

    def _motion(self, ctx: LoweringContext, joints: tuple[int, ...], dv_reference: ca.SX | None) -> None:
        """Link velocities, and accelerations at v̇ = ``dv_reference`` (None: 0), world."""
        nv = ctx.nv
        mask = np.zeros((nv, self.L))           # dof k moves link l
        for li, j in enumerate(joints):
            mask[sorted(ctx.moving_dofs(j)), li] = 1.0
        self.mask = mask
        Jw = ctx.joint_jacobians()
        dJw = ctx.param("dJ_joints", 6, nv, R.ModelTerm("dJ_joints"), "time variation of J_joints, world")
        self.Jw = Jw
        vm = ca.DM(mask) * ca.repmat(ctx.v, 1, self.L)                                  # nv×L
        Vs, As = Jw @ vm, dJw @ vm                                                       # 6×L spatial, world
        if dv_reference is not None:
            As = As + Jw @ (ca.DM(mask) * ca.repmat(dv_reference, 1, self.L))
        self.omega = Vs[3:, :]
        self.alpha = As[3:, :]
        self.vel = ca.horzcat(*[Vs[:3, li] + ca.cross(Vs[3:, li], self.P[:, li]) for li in range(self.L)])
        self.acc = ca.horzcat(*[As[:3, li] + ca.cross(As[3:, li], self.P[:, li])
                                + ca.cross(Vs[3:, li], self.vel[:, li]) for li in range(self.L)])
        _, Jc, dJc = ctx.com_terms()
        self.cdot = Jc @ ctx.v
        self.cddot = dJc if dv_reference is None else dJc + Jc @ dv_reference

    def _row_terms(self, Bi, k1=None, k2=None):
        """(W 3×L, a 1×L, t) of the quantity Biᵀ (c + k1 ċ + k2 c̈₀) (see :meth:`bound`): link j's
        term at (m_j, c_j + δ) is m_j (a_j + W_jᵀ δ) with W_j = R_jᵀ w_j in its frame; t is the
        quantity for the controller's model."""
        L, Rot = self.L, self.Rot
        point = Bi.T @ self.P                                                            # 1×L
        if k1 is not None:
            point = point + k1 * (Bi.T @ self.vel) + k2 * (Bi.T @ self.acc)
            W = []
            for li in range(L):
                w, a = self.omega[:, li], self.alpha[:, li]
                wv = Bi + k1 * ca.cross(Bi, w) + k2 * (ca.cross(Bi, a) + ca.dot(Bi, w) * w - ca.dot(w, w) * Bi)
                W.append(Rot[:, 3 * li: 3 * li + 3].T @ wv)
            W = ca.horzcat(*W)                                                           # 3×L, link frames
            t = ca.dot(Bi, self.c_nominal + k1 * self.cdot + k2 * self.cddot)
        else:
            W = ca.reshape(Bi.T @ Rot, 3, L)                                             # column l: R_lᵀ Bi
            t = ca.dot(Bi, self.c_nominal)
        return W, point + ca.sum1(W * self.c), t

    def bound(self, Bi, k1=None, k2=None) -> ca.SX:
        """An upper bound of max over the polytopes of Biᵀ (c + k1 ċ + k2 c̈₀)(φ) (Bi a 3-vector,
        world; c̈₀ the CoM acceleration at the reference v̇ — 0 unless :meth:`_motion` got one;
        k1 [s], k2 [s²] ≥ 0; None for the position alone).

        Link j contributes m_j Biᵀ(p_j + k1 v_j + k2 a_j) + (m_j c_j)ᵀ R_jᵀ w_j with v_j, a_j the
        velocity and drift acceleration of its origin and w_j = Bi + k1 Bi×ω_j + k2 (Bi×α_j +
        (Bi·ω_j) ω_j − |ω_j|² Bi) (rigid-body point kinematics), so the quantity is N(φ)/D(φ)
        with N, D linear in each link's (m_j, m_j c_j). For a fixed ratio t, max (N − t D) is a
        sum of per-link maxima: link j's term at (m_j (1 + x), c_j + δ), |x| ≤ X_j, is
        m_j (1 + x)(a_j − t + w'_j·δ) with a_j = Biᵀ(...) + w'_j·c_j, w'_j = R_jᵀ w_j; its maximum is
        m_j (s_j + X_j |s_j|) with s_j = a_j + max_δ w'_j·δ − t. From the nominal t, lower-bound
        steps t ← t + g(t)/D_max, then t + g(t)/D_min: an upper bound after any number of steps.
        """
        L = self.L
        m, X = self.m, self.X
        W, a_nominal, t = self._row_terms(Bi, k1, k2)
        # the links without uncertainty: Bi·(their ξ-moment) = D t_nominal − Σ_uncertain m_j a_j
        n0 = self.D_total * t - ca.sum2(m * a_nominal)
        reach = ca.horzcat(*[self._reach(li, W[:, li]) for li in range(L)])
        a = a_nominal + reach

        def g(tv):
            s = a - tv
            return n0 - tv * self.D0 + ca.sum2(m * (s + X * ca.fabs(s)))

        for _ in range(REFINEMENT_STEPS):
            t = t + ca.fmax(g(t), 0) / self.D_max
        return t + ca.fmax(g(t), 0) / self.D_min

    def _reach(self, li: int, w: ca.SX) -> ca.SX:
        """max over link ``li``'s CoM offsets δ of w·δ (w: 3×1, link frame): for a ±com box
        com·‖w‖₁, the value at its best corner (7 operations instead of 8 dot products and
        their maximum); for explicit vertices, the maximum over them."""
        box = self.boxes[li]
        if box is not None:
            return box * (ca.fabs(w[0]) + ca.fabs(w[1]) + ca.fabs(w[2])) if box > 0 else ca.SX(0)
        return ca.mmax(ca.DM(self.offsets[li]) @ w)

    def chance_bound(self, Bi, risk: float, k1=None, k2=None) -> ca.SX:
        """u with P(Biᵀ q(φ) > u) ≤ ``risk`` for q = c (k1, k2 None) or c + k1 ċ + k2 c̈₀ (as in
        :meth:`bound`), for random parameters: per link, the mass factor
        1 + x and the CoM offset δ independent of each other and of the other links', x uniform in
        ±X_j and δ uniform in the ±com box (for a polytope given by vertices: δ any zero-mean
        distribution on them); the means are the controller's model.

        With Y(u) = N(φ)ᵀBi − u D(φ) = Σ_j Y_j(u) + (certain links), Biᵀ q > u ⇔ Y(u) > 0. Y_j = m_j
        (1 + x)(s_j + w_j·δ), s_j = a_j − u and w_j = W_j as in :meth:`_row_terms`, has mean m_j
        s_j, so E[Y(u)] = D̂ (t − u), t = Biᵀ q̂ of the controller's model. A uniform variable on ±a
        is sub-Gaussian with variance proxy a²/3 (E e^{λU} = sinh(λa)/(λa) ≤ e^{λ²a²/6}), a
        zero-mean one on [lo, hi] with ((hi − lo)/2)² (Hoeffding's lemma); conditioning on x, Y_j −
        m_j s_j = m_j s_j x + m_j (1 + x) w_j·δ is sub-Gaussian with proxy σ_j² = m_j² (X_j² s_j²/3
        + (1 + X_j)² v_j), v_j = ‖w_j‖² com²/3 for the box (((max − min)/2)² of w_j·δ over the
        vertices otherwise). The links being independent, P(Y(u) > 0) ≤ risk once D̂ (t − u) +
        sqrt(2 ℓ Σ_j σ_j²) ≤ 0, ℓ = ln(1/risk). The fixed point u = t + sqrt(2 ℓ Σ σ_j²)/D̂ is found
        by iteration; the right side is Lipschitz in u with constant κ = sqrt(2ℓ/3) ‖m X‖₂ / D̂, so
        u_K + κ/(1 − κ) |u_K − u_{K−1}| is above it (and every u above it qualifies). The row uses
        the smaller of that and the worst-case :meth:`bound` (which holds with probability 1), and
        the worst case alone when κ ≥ 0.9."""
        L = self.L
        W, a_nominal, t = self._row_terms(Bi, k1, k2)
        var_offset = []
        for li in range(L):
            box = self.boxes[li]
            if box is not None:
                var_offset.append(ca.sumsqr(W[:, li]) * box ** 2 / 3.0)
            else:
                reach = ca.DM(self.offsets[li]) @ W[:, li]
                var_offset.append(((ca.mmax(reach) - ca.mmin(reach)) / 2) ** 2)
        var_offset = ca.horzcat(*var_offset)
        m, X = self.m, self.X
        ell = float(np.log(1.0 / risk))
        offset_part = ca.sum2(m ** 2 * (1 + X) ** 2 * var_offset)

        def step(u):
            s = a_nominal - u
            proxy = ca.sum2(m ** 2 * X ** 2 * s ** 2) / 3 + offset_part
            return t + ca.sqrt(2 * ell * proxy) / self.D_total

        u_prev, u = t, step(t)
        for _ in range(CHANCE_ITERATIONS - 1):
            u_prev, u = u, step(u)
        kappa = np.sqrt(2 * ell / 3) * ca.norm_2((m * X).T) / self.D_total
        safe = u + kappa / (1 - ca.fmin(kappa, 0.9)) * ca.fabs(u - u_prev)
        worst = self.bound(Bi, k1, k2)
        return ca.if_else(kappa < 0.9, ca.fmin(safe, worst), worst)

    def jacobian_spread(self) -> ca.SX:
        """γ (1×nv): for every φ in the polytopes and every horizontal unit Bi,
        |Biᵀ (J_com(φ) − Ĵ_com)_k| ≤ γ_k (column k of the CoM Jacobian, world xy).

        J_com(φ)_k − Ĵ_k = Σ_j Δu_jk / D(φ) with Δu_jk = m_j x (g_jk − Ĵ_k) + m_j (1 + x) J^ω_k × R_j δ,
        g_jk the velocity of link j's CoM point per unit v_k (0 unless dof k moves the link); so
        γ_k = Σ_j m_j (X_j ‖(g_jk − Ĵ_k)_xy‖ + (1 + X_j) ρ_j ‖J^ω_k‖) / D_min, ρ_j the largest ‖δ‖."""
        Jlin, Jang = self.Jw[:3, :], self.Jw[3:, :]
        _, Jc, _ = self.ctx.com_terms()
        nang = ca.sqrt(ca.sum1(Jang * Jang))                                              # 1×nv
        total = ca.SX.zeros(1, self.ctx.nv)
        from ..kinematics import skew
        for li in range(self.L):
            Rl = self.Rot[:, 3 * li: 3 * li + 3]
            pc = self.P[:, li] + Rl @ self.c[:, li]
            mrow = ca.DM(self.mask[:, li].reshape(1, -1))
            G = (Jlin - skew(pc) @ Jang) * ca.repmat(mrow, 3, 1)
            d = G[:2, :] - Jc[:2, :]
            spread = ca.sqrt(ca.sum1(d * d))
            rho = float(np.linalg.norm(self.offsets[li], axis=1).max())
            X = float(self.X[0, li])
            total += self.m[0, li] * (X * spread + (1 + X) * rho * nang * mrow)
        return total / self.D_min


def uncertain_joints(ctx: LoweringContext, task: S.CapturePoint, names: tuple[str, ...],
                     field: str = "robust") -> list[tuple[int, S.Polytope]]:
    """(pinocchio joint id, polytope) of every link the polytopes ``names`` cover (the task's
    ``field``), each link once."""
    from ..resolve import moving_links
    covered = uncertain_links(ctx.spec, ctx.robot)
    link_joint = moving_links(ctx.robot)
    polys = {p.name: p for p in ctx.spec.uncertainties}
    out: list[tuple[int, S.Polytope]] = []
    seen: dict[int, str] = {}
    for pname in names:
        poly = polys[pname]
        if not poly.mass < 1.0:
            raise LoweringError(poly.loc_of("mass"), f"uncertainty '{pname}': a mass error of "
                                f"{poly.mass:.0%} allows non-positive link masses", hint="use less than 100 %")
        for link in covered[pname]:
            j = link_joint[link]
            if j in seen:
                raise LoweringError(task.loc_of(field), f"link '{link}' is covered twice, by '{seen[j]}' and "
                                    f"'{pname}': its uncertainty would be counted twice")
            seen[j] = pname
            out.append((j, poly))
    return out
