"""Capture-point balance bounds (thesis eq. 3.2) and their robust form (eqs. 3.3–3.6).

Classic, with ξ = c_xy + ċ_xy/ω, ω = sqrt(g / h_c), the CoM height h_c above the support:

    B (c_xy + α ċ_xy + β) + D v̇ ≤ b,   D = (Δt/ω) B J_com,xy,  β = (Δt/ω) J̇_com,xy v,  α = Δt + 1/ω

where Bx ≤ b is the support polygon (convex hull of the contacts' corners, outward
unit normals, shrunk by ``margin``), computed every tick by the compiled function from the
contacts' poses.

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

import dataclasses
import itertools

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S

from .. import records as R
from ..lowering import LoweringContext, LoweringError, Rows
from ..resolve import uncertain_links
from ..support_hull import support_half_planes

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
    """(B (E×2), b (E), z (1)) of the support polygon — E the contacts' corners, one row per hull
    edge at most — as expressions of the contacts' world positions and rotations (tick parameters,
    read where pinocchio keeps them): the convex hull of the corners, exact every tick
    (:mod:`lexstack.compiler.support_hull`), and z their mean height [m]."""
    xs, ys, zs = [], [], []
    for name in task.support:
        p, Rw = ctx.contact_pose(name)
        for corner in ctx.spec.contact(name).corners:
            world = p + Rw @ ca.DM([float(v) for v in corner])
            xs.append(world[0])
            ys.append(world[1])
            zs.append(world[2])
    B, b = support_half_planes(xs, ys, task.margin, len(xs))
    return B, b, sum(zs[1:], zs[0]) / len(zs)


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
        law = ChanceLaw.of(task)
        likely = ca.vertcat(*[links.chance_bound(ca.vertcat(B[i, 0], B[i, 1], 0), task.risk, law) for i in range(E)])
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

    With ``chance`` instead of ``robust`` each end's bound is the chance bound
    (:meth:`UncertainLinkSet.chance_bound`) at risk/2, so the two ends of an edge together are
    passed with probability ≤ risk; with ``terms all`` the Jacobian's error on v̇ − w enters that
    bound as a tail term too (:meth:`UncertainLinkSet.jacobian_std`: ρ Σ_k σ_k instead of the
    worst case ρ Σ_k γ_k). The ω range stays a worst case over the polytopes, which holds with
    probability 1 since the distribution lives inside them."""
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
    law = ChanceLaw.of(task) if task.chance else None
    spread = step * ca.sum2(links.jacobian_std(law)) if full and law is not None else 0.0
    rows, ubs, names = [], [], []
    for end, cz in (("low", cz_lo), ("high", cz_hi)):
        s = ca.sqrt(ca.fmax(cz - z, 1e-3) / GRAVITY)
        k1, k2 = dt + s, s * dt
        for i in range(E):
            Bi = ca.vertcat(B[i, 0], B[i, 1], 0)
            BJ = B[i, :] @ J[:2, :]
            rows.append(ctx.on_v(k2 * BJ))
            if law is not None and full:
                slope, bound = links.chance_row(Bi, BJ, task.risk / 2, law, k1, k2, w, step, k2 * spread,
                                                k2 * reserve)
                rows[-1] = ctx.on_v(slope)
            elif law is not None:
                bound = links.chance_bound(Bi, task.risk / 2, law, k1, k2)
            else:
                bound = links.bound(Bi, k1, k2) + k2 * reserve
                if full:
                    # the row holds k2 B_i Ĵ v̇; the bound has J(φ) w in it, and the step's share
                    bound = bound - k2 * (BJ @ w)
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

    def chance_bound(self, Bi, risk: float, law: "ChanceLaw", k1=None, k2=None, spread=0.0, reserve=0.0) -> ca.SX:
        """u with P(Biᵀ q(φ) > u) ≤ ``risk`` for q = c (k1, k2 None) or c + k1 ċ + k2 c̈₀ (as in
        :meth:`bound`), for random parameters: per link, the mass factor 1 + x and the CoM offset δ
        independent of the other links', with the controller's model as their mean, distributed as
        ``law`` says (:class:`ChanceLaw`). ``spread`` [kg·m, like the proxies' square roots] is a
        further zero-mean term's tail scale (the CoM Jacobian's error on v̇ − w, ``terms all``);
        ``reserve`` [m] its worst case, which the worst-case alternative adds.

        With Y(u) = N(φ)ᵀBi − u D(φ) = Σ_j Y_j(u) + (certain links), Biᵀ q > u ⇔ Y(u) > 0. Y_j = m_j
        (1 + x)(s_j + w_j·δ), s_j = a_j − u and w_j = W_j as in :meth:`_row_terms`, has mean m_j
        s_j, so E[Y(u)] = D̂ (t − u), t = Biᵀ q̂ of the controller's model. Its centred part
        m_j (s_j x + (1 + x) w_j·δ) has the scale σ_j² = m_j² (c_x X_j² s_j² + f(X_j) v_j) with the
        law's constants (:class:`ChanceLaw`); the links being independent, the sum has the scale
        σ² = Σ_j σ_j² and (Minkowski) the spread term adds to its square root. P(Y(u) > 0) ≤ risk
        once D̂ (t − u) + k (sqrt(σ²) + spread) ≤ 0 with the law's tail factor k. The fixed point
        u = t + k (sqrt(σ²(u)) + spread)/D̂ is found by iteration; the right side is Lipschitz in u
        with constant κ = k sqrt(c_x) ‖m X‖₂ / D̂, so u_K + κ/(1 − κ) |u_K − u_{K−1}| is above it
        (and every u above it qualifies). The row uses the smaller of that and the worst case
        (:meth:`bound` plus ``reserve``, which holds with probability 1), and the worst case alone
        when κ ≥ 0.9."""
        safe, kappa = self._chance_fixed_point(Bi, risk, law, k1, k2, spread)[:2]
        worst = self.bound(Bi, k1, k2) + reserve
        return ca.if_else(kappa < 0.9, ca.fmin(safe, worst), worst)

    def _chance_fixed_point(self, Bi, risk: float, law: "ChanceLaw", k1=None, k2=None, spread=0.0):
        """(u_safe, κ, W, a, t, k) of :meth:`chance_bound` without its worst-case alternative."""
        L = self.L
        W, a_nominal, t = self._row_terms(Bi, k1, k2)
        var_offset = []
        for li in range(L):
            box = self.boxes[li]
            if box is not None:
                var_offset.append(law.box_scale(W[:, li], box))
            else:
                reach = ca.DM(self.offsets[li]) @ W[:, li]
                var_offset.append(((ca.mmax(reach) - ca.mmin(reach)) / 2) ** 2)
        var_offset = ca.horzcat(*var_offset)
        m, X = self.m, self.X
        k = law.tail(risk)
        offset_part = ca.sum2(m ** 2 * law.factor_scale(X) * var_offset)

        def step(u):
            s = a_nominal - u
            proxy = law.mass_coefficient * ca.sum2(m ** 2 * X ** 2 * s ** 2) + offset_part
            return t + k * (ca.sqrt(proxy) + spread) / self.D_total

        u_prev, u = t, step(t)
        for _ in range(CHANCE_ITERATIONS - 1):
            u_prev, u = u, step(u)
        kappa = k * np.sqrt(law.mass_coefficient) * ca.norm_2((m * X).T) / self.D_total
        safe = u + kappa / (1 - ca.fmin(kappa, 0.9)) * ca.fabs(u - u_prev)
        return safe, kappa, W, a_nominal, t, k

    def chance_row(self, Bi, BJ, risk: float, law: "ChanceLaw", k1, k2, w, step: float, spread, reserve):
        """(c 1×nv, o): a chance row over the whole capture point at v̇ = w + d, |d_k| ≤ ``step``,
        whose bound on Biᵀ ξ is U(d) = c v̇ + o (the row: c v̇ ≤ b_i − o): P(Biᵀ ξ(φ) > U(d)) ≤ risk
        for every such d. ``BJ`` = Biᵀ Ĵ_com,xy (1×nv), ``spread``/``reserve`` the Jacobian's
        tail scale and worst case over the step box (for the fallback, :meth:`chance_bound`).

        Per link the scale of the centred Y_j(u) is a Euclidean norm of an affine function of
        (u, d): ‖y_j(u) + F_j d‖ with y_j = (√c_x m_j X_j (a_j − u), √f m_j (com/√3) W_j) and F_j's
        column k = k2 (√c_x m_j X_j Biᵀ g_jk, √f m_j (com/√3) R_jᵀ(Bi × ω_k)) (g_jk, ω_k: the
        linear and angular velocity of link j's CoM point per unit v_k, 0 unless dof k moves it).
        With u0 the safe fixed point at d = 0, y0 = y(u0) and e the unit-u direction (√c_x m_j X_j),
        ‖a + b‖ ≤ ‖a‖ + aᵀb/‖a‖ + ‖b‖²/(2‖a‖) gives U(d) = u0 + cᵀd + R with the slope
        c = (k2 Biᵀ Ĵ + (k/D̂) Fᵀy0/‖y0‖)/(1 + β), β = (k/D̂) eᵀy0/‖y0‖ (|β| ≤ κ), and R the smaller
        root of α (ρS + R‖e‖)² = R (1 + β), α = k/(2 D̂ ‖y0‖), S = Σ_k ‖F_k − e c_k‖: the first-order
        effect of d is in the row's slope, only a second-order remainder is kept for the box. When
        that has no root (κ ≥ 0.9, a box too wide for the scale), the row is :meth:`chance_bound`'s
        (slope k2 Biᵀ Ĵ, the Jacobian's tail added for the whole box) — as for the ``any`` law and
        polytopes given by vertices, whose scales are not Euclidean norms."""
        fallback = (k2 * BJ, self.chance_bound(Bi, risk, law, k1, k2, spread, reserve) - k2 * (BJ @ w))
        if law.l1_box or any(box is None for box in self.boxes):
            return fallback
        u0, kappa, W, a_nominal, t, k = self._chance_fixed_point(Bi, risk, law, k1, k2)
        m, X = self.m, self.X
        cx = np.sqrt(law.mass_coefficient)
        D = self.D_total
        Jlin, Jang = self.Jw[:3, :], self.Jw[3:, :]
        from ..kinematics import skew
        y_norm2 = 0.0
        Fy = ca.SX.zeros(1, self.ctx.nv)          # Fᵀ y0
        eF = ca.SX.zeros(1, self.ctx.nv)          # eᵀ F_k
        F2 = ca.SX.zeros(1, self.ctx.nv)          # ‖F_k‖²
        e2 = 0.0
        ey = 0.0
        bx, by = Bi[0], Bi[1]
        for li in range(self.L):
            Xl, box = float(X[0, li]), self.boxes[li]
            ml = m[0, li]
            Rl = self.Rot[:, 3 * li: 3 * li + 3]
            e_l = cx * ml * Xl
            y_mass = e_l * (a_nominal[0, li] - u0)
            d_scale = np.sqrt(float(law.factor_scale(Xl))) * box / np.sqrt(3.0)
            wv = Rl @ W[:, li]                                                            # world
            y_norm2 = y_norm2 + y_mass ** 2 + (d_scale * ml) ** 2 * ca.sumsqr(W[:, li])
            e2, ey = e2 + e_l ** 2, ey + e_l * y_mass
            dofs = np.nonzero(self.mask[:, li])[0]
            if not dofs.size:
                continue
            pc = self.P[:, li] + Rl @ self.c[:, li]
            cols = [int(kk) for kk in dofs]
            Gl = Jlin[:, cols] - skew(pc) @ Jang[:, cols]                                   # 3×|dofs|
            om = Jang[:, cols]
            f_mass = k2 * e_l * (bx * Gl[0, :] + by * Gl[1, :])                             # 1×|dofs|
            cross = ca.vertcat(by * om[2, :], -bx * om[2, :], bx * om[1, :] - by * om[0, :])  # Bi × ω_k, world
            f_delta2 = (k2 * d_scale * ml) ** 2 * ca.sum1(cross * cross)
            fy = f_mass * y_mass + (k2 * d_scale ** 2 * ml ** 2) * (wv.T @ cross)
            for pos, kk in enumerate(cols):
                Fy[0, kk] += fy[0, pos]
                eF[0, kk] += e_l * f_mass[0, pos]
                F2[0, kk] += f_mass[0, pos] ** 2 + f_delta2[0, pos]
        c, R, valid = linearised_chance_slope(u0, y_norm2, ey, e2, Fy, eF, F2, k2 * BJ, k, D, step)
        valid = ca.logic_and(valid, kappa < 0.9)
        offset = u0 + R - c @ w
        # the refined row where it exists and is not looser at v̇ = w than the fallback's
        use = ca.logic_and(valid, u0 + R <= fallback[1] + k2 * (BJ @ w))
        return (ca.if_else(use, c, fallback[0]), ca.if_else(use, offset, fallback[1]))

    def jacobian_std(self, law: "ChanceLaw") -> ca.SX:
        """σ (1×nv): for every horizontal unit Bi, the scale (as in :meth:`chance_bound`) of
        Biᵀ (J_com(φ) − Ĵ_com)_k D(φ), the CoM Jacobian's error on v̇_k weighted by the mass.

        Its numerator Σ_j m_j ((1 + x) (g_jk + J^ω_k × R_j δ) − Ĵ_k) − (Σ_j m_j x) Ĵ_k... is, per
        link, m_j (x (g_jk − Ĵ_k) + (1 + x) J^ω_k × R_j δ) with g_jk the velocity of link j's CoM
        point per unit v_k (0 unless dof k moves the link): scale² m_j² (c_x X_j² ‖(g_jk − Ĵ_k)_xy‖²
        + f(X_j) e_j ‖J^ω_k‖²) with e_j the law's scale of a unit direction's reach over the CoM
        polytope (Biᵀ(ω × Rδ) = (R_jᵀ(Bi × ω))·δ and ‖Bi × ω‖ ≤ ‖ω‖). Independent links: the squares
        add. The row's v̇ − w lies in the ±ρ box, so its term's scale is at most ρ Σ_k σ_k
        (Minkowski), the chance counterpart of :meth:`jacobian_spread`."""
        Jang = self.Jw[3:, :]
        ang2 = ca.sum1(Jang * Jang)                                                        # 1×nv
        total = ca.SX.zeros(1, self.ctx.nv)
        for li, mrow, d in self._com_point_jacobian_errors():
            X = float(self.X[0, li])
            box = self.boxes[li]
            reach = (law.unit_box_scale(box) if box is not None
                     else float(np.linalg.norm(self.offsets[li], axis=1).max()) ** 2)
            total += self.m[0, li] ** 2 * (law.mass_coefficient * X ** 2 * ca.sum1(d * d)
                                           + law.factor_scale(X) * reach * ang2 * mrow)
        return ca.sqrt(total)

    def _com_point_jacobian_errors(self):
        """Per uncertain link: (index, mask row 1×nv of the dofs that move it, (g_jk − Ĵ_k)_xy 2×nv),
        g_jk the velocity of its CoM point (controller's model) per unit v_k, world."""
        from ..kinematics import skew
        Jlin, Jang = self.Jw[:3, :], self.Jw[3:, :]
        _, Jc, _ = self.ctx.com_terms()
        for li in range(self.L):
            Rl = self.Rot[:, 3 * li: 3 * li + 3]
            pc = self.P[:, li] + Rl @ self.c[:, li]
            mrow = ca.DM(self.mask[:, li].reshape(1, -1))
            G = (Jlin - skew(pc) @ Jang) * ca.repmat(mrow, 3, 1)
            yield li, mrow, G[:2, :] - Jc[:2, :]

    def jacobian_spread(self) -> ca.SX:
        """γ (1×nv): for every φ in the polytopes and every horizontal unit Bi,
        |Biᵀ (J_com(φ) − Ĵ_com)_k| ≤ γ_k (column k of the CoM Jacobian, world xy).

        J_com(φ)_k − Ĵ_k = Σ_j Δu_jk / D(φ) with Δu_jk = m_j x (g_jk − Ĵ_k) + m_j (1 + x) J^ω_k × R_j δ,
        g_jk the velocity of link j's CoM point per unit v_k (0 unless dof k moves the link); so
        γ_k = Σ_j m_j (X_j ‖(g_jk − Ĵ_k)_xy‖ + (1 + X_j) ρ_j ‖J^ω_k‖) / D_min, ρ_j the largest ‖δ‖."""
        Jang = self.Jw[3:, :]
        nang = ca.sqrt(ca.sum1(Jang * Jang))                                              # 1×nv
        total = ca.SX.zeros(1, self.ctx.nv)
        for li, mrow, d in self._com_point_jacobian_errors():
            spread = ca.sqrt(ca.sum1(d * d))
            rho = float(np.linalg.norm(self.offsets[li], axis=1).max())
            X = float(self.X[0, li])
            total += self.m[0, li] * (X * spread + (1 + X) * rho * nang * mrow)
        return total / self.D_min


def linearised_chance_slope(u0, y_norm2, ey, e2, Fy, eF, F2, slope0, k: float, D, step: float):
    """(c, R, valid) of :meth:`UncertainLinkSet.chance_row`: for the condition
    t + slope0·d + (k/D) ‖y0 − (u − u0) e + F d‖ ≤ u, which u0 meets at d = 0, the affine
    u = u0 + c·d + R meets it for every |d_k| ≤ ``step`` where ``valid``. Given by the sums
    ‖y0‖² (``y_norm2``), eᵀy0, ‖e‖², Fᵀy0 (1×n), eᵀF_k, ‖F_k‖² (1×n); CasADi expressions or numbers."""
    y_norm = ca.sqrt(ca.fmax(y_norm2, 1e-30))
    beta = (k / D) * ey / y_norm
    c = (slope0 + (k / D) * Fy / y_norm) / (1 + beta)
    G2 = ca.fmax(F2 - 2 * c * eF + c ** 2 * e2, 0)
    S = ca.sum2(ca.sqrt(G2))
    alpha = k / (2 * D * y_norm)
    e_norm = ca.sqrt(e2)
    p = (1 + beta) - 2 * alpha * step * S * e_norm
    C = alpha * step ** 2 * S ** 2
    disc = p ** 2 - 4 * alpha * e_norm ** 2 * C
    R = 2 * C / ca.fmax(p + ca.sqrt(ca.fmax(disc, 0)), 1e-12)
    valid = ca.logic_and(ca.logic_and(p > 0, disc >= 0), 1 + beta > 0)
    return c, R, valid


@dataclasses.dataclass(frozen=True)
class ChanceLaw:
    """What a chance row assumes of each link's random mass factor 1 + x (|x| ≤ X) and CoM offset δ
    (in the link's polytope), independent across links, with the controller's model as the mean of
    each link's mass and of its first moment m c; and how it turns a scale into a tail.

    * ``uniform`` — x uniform in ±X, δ uniform in the ±com box, independent (for a polytope given
      by vertices: any zero-mean law on them). Rigorous: a uniform variable on ±a is sub-Gaussian
      with variance proxy a²/3 (its variance), a bounded zero-mean one with ((hi − lo)/2)²
      (Hoeffding's lemma); the factor (1 + x) on δ's term is bounded by (1 + X)². Tail: P(Y > k σ)
      ≤ e^{−k²/2}, k = sqrt(2 ln(1/risk)) (3.03 at 1 %).
    * ``any`` — any law inside the polytope with those means (the vertex law too): Hoeffding's
      lemma for every term — proxy X² for x, (com ‖w‖₁)² for w·δ over the box. Rigorous, wider.
    * ``gaussian`` — the sum treated as normal with its exact variance under the uniform law
      (variance X²/3 for x, ‖w‖² com²/3 for w·δ, E(1 + x)² = 1 + X²/3): k = Φ⁻¹(1 − risk) (2.33 at
      1 %). A model, not a bound: it holds as far as the central limit theorem does for the
      robot's few dozen links.
    """

    name: str
    #: c_x: the scale of x per X², and whether the tail is Gaussian
    mass_coefficient: float
    gaussian: bool
    #: whether δ's box term uses the ℓ1 reach (any law) or the uniform variance
    l1_box: bool
    #: whether (1 + x)² is bounded by (1 + X)² (sub-Gaussian proxies) or averaged (variance)
    worst_factor: bool

    @staticmethod
    def of(task: S.CapturePoint) -> "ChanceLaw":
        return CHANCE_LAWS[task.law or "uniform"]

    def tail(self, risk: float) -> float:
        """k with P(Y > k σ) ≤ risk for a sum Y of scale σ under this law."""
        if self.gaussian:
            from statistics import NormalDist
            return NormalDist().inv_cdf(1.0 - risk)
        return float(np.sqrt(2.0 * np.log(1.0 / risk)))

    def factor_scale(self, X):
        """The bound on (1 + x)² that multiplies δ's term (X a number or a 1×L row)."""
        return (1 + X) ** 2 if self.worst_factor else 1 + X ** 2 / 3

    def box_scale(self, w, box: float):
        """The scale² of w·δ for δ in the ±``box`` box (w a 3-vector, link frame)."""
        if self.l1_box:
            return (box * (ca.fabs(w[0]) + ca.fabs(w[1]) + ca.fabs(w[2]))) ** 2
        return ca.sumsqr(w) * box ** 2 / 3.0

    def unit_box_scale(self, box: float) -> float:
        """The largest scale² of u·δ over the ±``box`` box for a unit vector u (‖u‖₁ ≤ √3)."""
        return 3.0 * box ** 2 if self.l1_box else box ** 2 / 3.0


CHANCE_LAWS = {
    "uniform": ChanceLaw("uniform", 1.0 / 3.0, gaussian=False, l1_box=False, worst_factor=True),
    "any": ChanceLaw("any", 1.0, gaussian=False, l1_box=True, worst_factor=True),
    "gaussian": ChanceLaw("gaussian", 1.0 / 3.0, gaussian=True, l1_box=False, worst_factor=False),
}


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
