"""Equations of motion and rigid contacts (thesis eq. 3.1), to be declared in a hard level.

With x = (v̇, f) and the forces f of the active contacts (per contact its wrench, or its
corner forces, world frame; see :class:`~lexstack.compiler.lowering.ContactInfo`):

    M v̇ + h = Sᵀ τ + J_cᵀ f      (J_cᵀ f = J_6ᵀ (F, Mo) per contact: total force, moment about its frame)

The floating-base rows (no actuator) are kept as equalities; the actuated rows
define τ = M_a v̇ + h_a − J_c,aᵀ f, which is eliminated (see :func:`torque_map`).
Each contact frame has zero acceleration: J_6 v̇ + J̇_6 v = 0 (6 rows per contact, the 3
translational ones for a point contact;
the four corners of a rigid sole move together, so 6 rows are enough and avoid
the rank-deficient 12). With the contact's ``kp``/``kd`` the right-hand side also
pulls the frame back to its pose at start, −kp e − kd J_6 v (e: position and
rotation-vector error, world frame), which stops acceleration-level drift.
"""
from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin

from lexstack.dsl import spec as S

from ..kinematics import log3
from ..lowering import LoweringContext, Rows

#: the spec node this family lowers
TASK = S.EquationsOfMotion


def contact_force_map(ctx: LoweringContext) -> ca.SX:
    """J_cᵀ f as an (nv × n) matrix acting on x: per contact J_6ᵀ (F, Mo), its frame's
    world-aligned Jacobian times its total force and its moment about the frame origin (for corner
    forces the same as Σ J_iᵀ f_i over the corners' Jacobians)."""
    nv = ctx.nv
    total = ca.SX.zeros(nv, ctx.n)
    for name in ctx.contacts:
        J6, _, _, _ = ctx.contact_terms(name)
        F, Mo = ctx.contact_wrench(name)
        total += J6[:3, :].T @ F + J6[3:, :].T @ Mo
    return total


def torque_map(ctx: LoweringContext) -> tuple[ca.SX, ca.SX]:
    """(A, b) with τ = A x + b for the actuated joints."""
    M, h = ctx.model_M(), ctx.model_h()
    base = ctx.robot.base_nv
    A = ctx.on_v(M[base:, :]) - contact_force_map(ctx)[base:, :]
    return A, h[base:]


def lower(task: S.EquationsOfMotion, ctx: LoweringContext) -> Rows:
    blocks, rhs, names = [], [], []
    base = ctx.robot.base_nv
    if base:
        M, h = ctx.model_M(), ctx.model_h()
        blocks.append(ctx.on_v(M[:base, :]) - contact_force_map(ctx)[:base, :])
        rhs.append(-h[:base])
        names += [f"{task.label}[base:{i}]" for i in range(base)]
    for name in task.contacts:
        J6, dJv, R, p = ctx.contact_terms(name)
        c = ctx.spec.contact(name)
        point = ctx.contacts[name].point
        J = J6[:3, :] if point else J6                  # a point: its position only, the foot may turn
        blocks.append(ctx.on_v(J))
        target = -(dJv[:3] if point else dJv)
        if c.kd > 0:
            target = target - c.kd * (J @ ctx.v)
        if c.kp > 0:
            p0, R0 = ctx.contact_pose_at_start(name)
            target = target - c.kp * ((p - p0) if point else ca.vertcat(p - p0, log3(R @ R0.T)))
        rhs.append(target)
        names += [f"{task.label}[{name}:{a}]" for a in (("x", "y", "z") if point else
                                                         ("x", "y", "z", "rx", "ry", "rz"))]
    if not blocks:
        # fixed base without contacts: the dynamics only define τ; nothing to constrain
        return Rows(ca.SX.zeros(0, ctx.n), ca.SX.zeros(0, 1), ca.SX.zeros(0, 1), True, [])
    b = ca.vertcat(*rhs)
    return Rows(ca.vertcat(*blocks), b, b, True, names)


#: configurations the contact rows' rank is measured at (the robot's neutral one and seeded random ones)
RANK_SAMPLES, RANK_SEED, RANK_RTOL = 3, 0, 1e-9


def contact_rows_rank(robot, frames_and_sizes, q: np.ndarray) -> tuple[int, np.ndarray]:
    """(rank, stacked rows) of the rigid-contact rows at q: per contact its frame's world-aligned
    Jacobian, 6 rows for a sole, the 3 translational ones for a point."""
    model = robot.model
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    blocks = []
    for frame, rows in frames_and_sizes:
        J = pin.getFrameJacobian(model, data, robot.frame_id(frame), pin.LOCAL_WORLD_ALIGNED)
        blocks.append(J[:rows])
    J = np.vstack(blocks) if blocks else np.zeros((0, model.nv))
    if not J.size:
        return 0, J
    s = np.linalg.svd(J, compute_uv=False)
    return int((s > RANK_RTOL * max(1.0, s[0])).sum()), J


def check_robot(task: S.EquationsOfMotion, spec: S.Spec, robot) -> list[tuple[str, str, str]]:
    """Rigid contacts that over-constrain the robot: their rows (6 per sole, 3 per point contact)
    are linearly dependent at every sampled configuration — e.g. 6-D soles on the feet of 3-joint
    legs (4 × 6 rows on 18 velocities). Once anything moves such rows are inconsistent and the hard
    level is infeasible every tick; solvers also refuse dependent equalities outright."""
    if not task.contacts or not robot.floating:
        return []
    contacts = [spec.contact(name) for name in task.contacts]
    sizes = [(c.frame, 3 if isinstance(c, S.PointContact) else 6) for c in contacts]
    rng = np.random.default_rng(RANK_SEED)
    lo, hi = robot.position_limits()
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    configurations = [robot.neutral()] + [robot.configuration(rng.uniform(lo, hi))
                                          for _ in range(RANK_SAMPLES - 1)]
    best = max(contact_rows_rank(robot, sizes, q)[0] for q in configurations)
    rows = sum(n for _, n in sizes)
    if best >= rows:
        return []
    # the first contact whose rows are (partly) dependent on those before it
    culprit = next((contacts[k - 1] for k in range(1, len(sizes) + 1)
                    if contact_rows_rank(robot, sizes[:k], configurations[0])[0] < sum(n for _, n in sizes[:k])),
                   None)
    message = (f"the rigid contacts {', '.join(task.contacts)} give {rows} contact rows but only {best} are "
               f"independent: they over-constrain the robot, and the hard level is infeasible as soon as it moves")
    hint = "a foot that touches at a point (a leg with fewer than 6 joints) is a point_contact(frame F, normal ...)"
    if culprit is not None:
        jid = robot.model.frames[robot.frame_id(culprit.frame)].parentJoint
        chain = []
        while jid > (1 if robot.floating else 0):
            chain.append(robot.model.names[jid])
            jid = robot.model.parents[jid]
        kind = "6-D sole" if isinstance(culprit, S.Sole) else "point contact"
        message += (f"; '{culprit.name}' is a {kind} on {culprit.frame}, which {len(chain)} joint(s) move "
                    f"({', '.join(reversed(chain))}) besides the base")
        if isinstance(culprit, S.Sole) and len(chain) < 6:
            hint = (f"declare '{culprit.name}' (and any other foot on such a leg) as a point contact: "
                    f"point_contact(frame {culprit.frame}, "
                    f"normal [0, 0, 1], mu {culprit.mu:g}) (a 3-D force, no moment)")
    return [("contacts", message, hint)]
