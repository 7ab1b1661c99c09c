"""Forward kinematics of a pinocchio model written in CasADi.

:class:`SymbolicKinematics` rebuilds the joint chain of a ``pinocchio.Model`` as
CasADi SX expressions of the configuration. Jacobians are taken with CasADi's
differentiation with respect to a tangent increment δ ∈ R^nv applied at q
(q ⊕ δ), so they map joint velocities v to world-frame velocities exactly as
pinocchio's ``LOCAL_WORLD_ALIGNED`` Jacobians do, for fixed and floating bases.

Conventions: world-frame positions in m, rotation matrices world-from-frame;
for a free-flyer root, v = (linear velocity in the base frame, angular velocity in
the base frame, joint velocities) like pinocchio.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from .robots import RobotModel

from lexstack.dsl.errors import LexstackError


class KinematicsError(LexstackError, ValueError):
    """The model uses a joint type the symbolic kinematics do not support."""


def skew(w) -> ca.SX:
    """[w]× for a 3-vector."""
    return ca.vertcat(ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0))


def rodrigues(axis: np.ndarray, angle) -> ca.SX:
    """Rotation by ``angle`` [rad] about the unit ``axis`` (constant)."""
    k = ca.DM(axis.reshape(3, 1))
    kx = skew(k)
    return ca.SX.eye(3) + ca.sin(angle) * kx + (1 - ca.cos(angle)) * (kx @ kx)


def quat_to_rot(qx, qy, qz, qw) -> ca.SX:
    """Rotation matrix of a (not necessarily unit) quaternion, normalised."""
    n = ca.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    x, y, z, w = qx / n, qy / n, qz / n, qw / n
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


@dataclass
class Pose:
    """A symbolic placement: world position ``p`` (3×1, m) and rotation ``R`` (3×3, world from frame)."""

    R: ca.SX
    p: ca.SX

    def act(self, other: "Pose") -> "Pose":
        return Pose(self.R @ other.R, self.p + self.R @ other.p)

    def point(self, local) -> ca.SX:
        return self.p + self.R @ ca.DM(np.asarray(local, dtype=float).reshape(3, 1))


def _const_pose(M: pin.SE3) -> Pose:
    return Pose(ca.SX(ca.DM(M.rotation)), ca.SX(ca.DM(M.translation.reshape(3, 1))))


class SymbolicKinematics:
    """CasADi forward kinematics of ``robot`` at ``q ⊕ δ ⊕ ε``.

    ``q`` has nq symbols; ``delta`` and ``eps`` are two tangent increments (nv each),
    both zero at the evaluation point. :meth:`jacobian` differentiates along ε (so
    J maps v to the expression's rate), :meth:`bias_acceleration` differentiates
    J(q ⊕ δ) v along δ = v, which is J̇ v. Expressions returned by queries still
    contain the increments; :meth:`at_zero` removes them.
    """

    def __init__(self, robot: RobotModel, q: ca.SX | None = None):
        self.robot = robot
        model = robot.model
        self.q = q if q is not None else ca.SX.sym("q", model.nq)
        self.delta = ca.SX.sym("delta", model.nv)
        self.eps = ca.SX.sym("eps", model.nv)
        self._joint_poses: list[Pose] = []
        self._build(model)
        self._frame_cache: dict[str, Pose] = {}
        #: set once :meth:`com` has baked the compile-time model's inertias into an expression
        self.used_inertias = False

    # -- construction -----------------------------------------------------------------
    def _joint_motion(self, joint, q, d, e) -> Pose:
        """Placement of the joint's child frame relative to its parent-side frame, at q ⊕ d ⊕ e."""
        sn = joint.shortname()
        iq, iv = joint.idx_q, joint.idx_v
        if sn in ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"):
            axis = {"JointModelRX": np.array([1.0, 0, 0]), "JointModelRY": np.array([0, 1.0, 0]),
                    "JointModelRZ": np.array([0, 0, 1.0])}.get(sn)
            if axis is None:
                axis = np.asarray(joint.extract().axis).reshape(3)
            return Pose(rodrigues(axis, q[iq] + d[iv] + e[iv]), ca.SX.zeros(3, 1))
        if sn in ("JointModelRUBX", "JointModelRUBY", "JointModelRUBZ"):
            axis = {"JointModelRUBX": np.array([1.0, 0, 0]), "JointModelRUBY": np.array([0, 1.0, 0]),
                    "JointModelRUBZ": np.array([0, 0, 1.0])}[sn]
            angle = ca.atan2(q[iq + 1], q[iq]) + d[iv] + e[iv]
            return Pose(rodrigues(axis, angle), ca.SX.zeros(3, 1))
        if sn in ("JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"):
            axis = {"JointModelPX": np.array([1.0, 0, 0]), "JointModelPY": np.array([0, 1.0, 0]),
                    "JointModelPZ": np.array([0, 0, 1.0])}.get(sn)
            if axis is None:
                axis = np.asarray(joint.extract().axis).reshape(3)
            return Pose(ca.SX.eye(3), ca.DM(axis.reshape(3, 1)) * (q[iq] + d[iv] + e[iv]))
        if sn == "JointModelFreeFlyer":
            R0 = quat_to_rot(q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6])
            p0 = q[iq: iq + 3]
            # each increment to first order: p + R δ_lin, R (I + [δ_ang]×) — exact for the first
            # derivative in each increment at zero, which is all Jacobians and J̇v need
            p1 = p0 + R0 @ d[iv: iv + 3]
            R1 = R0 @ (ca.SX.eye(3) + skew(d[iv + 3: iv + 6]))
            p = p1 + R1 @ e[iv: iv + 3]
            R = R1 @ (ca.SX.eye(3) + skew(e[iv + 3: iv + 6]))
            return Pose(R, p)
        raise KinematicsError(f"joint '{self.robot.model.names[joint.id]}' of type {sn} is not supported")

    def _build(self, model: pin.Model) -> None:
        poses: list[Pose] = [Pose(ca.SX.eye(3), ca.SX.zeros(3, 1))]
        for jid in range(1, model.njoints):
            parent = model.parents[jid]
            placement = _const_pose(model.jointPlacements[jid])
            motion = self._joint_motion(model.joints[jid], self.q, self.delta, self.eps)
            poses.append(poses[parent].act(placement).act(motion))
        self._joint_poses = poses

    # -- queries ----------------------------------------------------------------------
    def joint_pose(self, jid: int) -> Pose:
        return self._joint_poses[jid]

    def frame_pose(self, name: str) -> Pose:
        """World placement of a pinocchio frame (link, joint or fixed frame)."""
        if name not in self._frame_cache:
            fid = self.robot.frame_id(name)
            f = self.robot.model.frames[fid]
            self._frame_cache[name] = self._joint_poses[f.parentJoint].act(_const_pose(f.placement))
        return self._frame_cache[name]

    def joint_positions(self) -> ca.SX:
        """The actuated joints' positions at q ⊕ δ ⊕ ε (n_actuated × 1) [rad or m]; a continuous
        joint's angle is atan2 of its (cos, sin) entries plus its increments."""
        r = self.robot
        out = []
        for i, (iq, iv) in enumerate(zip(r.joint_iq, r.joint_iv)):
            base = ca.atan2(self.q[iq + 1], self.q[iq]) if r.continuous[i] else self.q[iq]
            out.append(base + self.delta[iv] + self.eps[iv])
        return ca.vertcat(*out)

    def com(self) -> ca.SX:
        """Centre of mass of the whole robot, world frame, m, with the inertias of the model the
        stack is compiled with (recorded: the runtime then refuses another controller model)."""
        self.used_inertias = True
        model = self.robot.model
        total = 0.0
        acc = ca.SX.zeros(3, 1)
        for jid in range(1, model.njoints):
            inertia = model.inertias[jid]
            if inertia.mass <= 0:
                continue
            acc += inertia.mass * self._joint_poses[jid].point(inertia.lever)
            total += inertia.mass
        return acc / total

    def jacobian(self, expr: ca.SX) -> ca.SX:
        """∂expr/∂v at the evaluation point: rows of expr × nv, maps v to the expression's rate."""
        return self.at_zero(ca.jacobian(expr, self.eps))

    def bias_acceleration(self, expr: ca.SX, v: ca.SX) -> ca.SX:
        """J̇(q, v) v for ``expr`` (the expression's acceleration when v̇ = 0)."""
        jv = ca.jacobian(expr, self.eps) @ v
        jv = ca.substitute(jv, self.eps, ca.SX.zeros(self.eps.shape))
        return self.at_zero(ca.jacobian(jv, self.delta) @ v)

    def at_zero(self, expr: ca.SX) -> ca.SX:
        """The expression at δ = ε = 0, i.e. at q itself."""
        zero = ca.SX.zeros(self.delta.shape)
        return ca.substitute(ca.substitute(expr, self.delta, zero), self.eps, zero)


def log3(R: ca.SX) -> ca.SX:
    """Rotation vector (axis · angle, rad) of a rotation matrix; smooth near the identity."""
    cos_t = ca.fmin(ca.fmax((ca.trace(R) - 1) / 2, -1 + 1e-12), 1 - 1e-12)
    theta = ca.acos(cos_t)
    w = ca.vertcat(R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1])
    small = theta < 1e-4
    factor = ca.if_else(small, 0.5 + theta * theta / 12, theta / (2 * ca.sin(theta)))
    return factor * w
