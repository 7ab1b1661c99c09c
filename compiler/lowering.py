"""The lowering context shared by all task families, and the rows they produce.

A task family (one module under ``compiler/tasks``) has one contract::

    lower(task, ctx) -> Rows

returning affine rows ``lb ≤ A x ≤ ub`` in the decision variables ``x`` as CasADi
expressions of the tick's parameters. Equality rows have ``lb == ub``.

Decision variables ``x``:
  * velocity mode: joint velocities v (nv; q̇ for a fixed base), rad/s or m/s;
  * torque mode: (v̇ [nv], f) — accelerations and, per contact, either its world-frame wrench
    (force [N], moment about the contact frame's origin [N m]; 6 entries) or a world-frame force
    per corner [N] (3 each; see :func:`wrench_contact`); torques are eliminated:
    τ = M_a v̇ + h_a − J_aᵀ f.

Parameters are registered with :meth:`LoweringContext.param` with the typed input
record (:mod:`lexstack.compiler.records`) that tells the runtime how to fill them.
"""
from __future__ import annotations

import fnmatch
from dataclasses import dataclass

import casadi as ca
import numpy as np

from lexstack.dsl import spec as S
from lexstack.dsl.errors import LexstackError

from . import records as R
from .kinematics import SymbolicKinematics, skew
from .records import TickInput
from .robots import RobotModel
from .skin import SkinCell
from .wrench_cone import DegenerateConeError, spans_wrenches, wrench_cone


@dataclass
class Rows:
    """Rows ``lb ≤ A x ≤ ub`` of one task: A (m×n), lb and ub (m×1) CasADi expressions."""

    A: ca.SX
    lb: ca.SX
    ub: ca.SX
    eq: bool
    names: list[str]

    @property
    def m(self) -> int:
        return int(self.A.shape[0])


@dataclass(frozen=True)
class ParamSlot:
    """One parameter of the compiled function: a (rows × cols) matrix named ``name`` whose
    value each tick comes from its ``input`` record."""

    name: str
    rows: int
    cols: int
    input: TickInput
    doc: str

    @property
    def size(self) -> int:
        return self.rows * self.cols


@dataclass(frozen=True)
class Variable:
    name: str
    start: int
    size: int
    doc: str


class LoweringError(LexstackError, ValueError):
    """A task cannot be lowered; carries the spec position."""

    def __init__(self, loc, message: str, hint: str | None = None):
        super().__init__(message)
        self.loc = loc
        self.message = message
        self.hint = hint


@dataclass
class ContactInfo:
    """A contact's corner points and where its forces sit in x (torque mode): its wrench (6
    entries: world-frame force, then moment about the contact frame's origin) when ``wrench``,
    else one world-frame force per corner (3 each)."""

    name: str
    frame: str
    corners: np.ndarray          # (k, 3) in the contact frame, m
    mu: float
    min_force: float
    force_start: int             # index in x of the contact's first force entry
    wrench: bool = False
    #: a point contact's surface normal (world frame, unit); None for a sole (its frame's z)
    normal: np.ndarray | None = None

    @property
    def point(self) -> bool:
        return self.normal is not None

    @property
    def size(self) -> int:
        """Entries of x the contact's forces take."""
        return 6 if self.wrench else 3 * len(self.corners)


def wrench_contact(spec: S.Spec, name: str) -> bool:
    """Whether a contact's forces are one 6D wrench rather than a force per corner. Both describe
    the same set of wrenches when no corner has a minimum normal force (the wrench's friction rows
    are the faces of the cone its corner forces make, :mod:`lexstack.compiler.wrench_cone`); the
    wrench is used then, if its corners do not lie on one line and its cone has no more faces than
    the corners have friction rows (a rectangle's 16 faces against 20 rows with 4-face pyramids;
    8-face pyramids give the cone 84 faces, so corners it is)."""
    c = spec.contact(name)
    corners = np.asarray(c.corners, dtype=float)
    if c.min_force > 0 or not spans_wrenches(corners):
        return False
    from scipy.spatial import QhullError
    for _, task in spec.tasks():
        if isinstance(task, S.FrictionCone) and name in task.contacts:
            try:
                cone = wrench_cone(corners, task.pyramid_mu(c.mu), task.faces)
            except (QhullError, DegenerateConeError):
                # a cone Qhull cannot take, or whose faces are not facets (nearly degenerate corners,
                # μ near 0): corner forces describe the same wrenches without the cone
                return False
            if len(cone) > (task.faces + 1) * len(corners):
                return False
    return True


class LoweringContext:
    """Everything a task family needs to build its rows."""

    def __init__(self, spec: S.Spec, robot: RobotModel, cells: dict[str, list[SkinCell]]):
        self.spec = spec
        self.robot = robot
        self.mode = spec.control.mode
        self.dt = spec.control.dt
        self.cells = cells
        self.params: dict[str, tuple[ParamSlot, ca.SX]] = {}
        self.nv = robot.nv
        self.n_act = robot.n_actuated
        self.q = self.param("q", robot.nq, 1, R.StateInput("q"), "configuration (pinocchio order)")
        self.v = self.param("v", robot.nv, 1, R.StateInput("v"), "generalized velocity (pinocchio order)")
        self.kin = SymbolicKinematics(robot, self.q)
        self.contacts: dict[str, ContactInfo] = {}
        self.variables: list[Variable] = []
        if self.mode == "velocity":
            self.variables.append(Variable("v", 0, robot.nv, "commanded generalized velocity [rad/s, m/s]"))
            self.n = robot.nv
        else:
            self.variables.append(Variable("dv", 0, robot.nv, "generalized acceleration [rad/s^2, m/s^2]"))
            start = robot.nv
            eom = [t for _, t in spec.tasks() if isinstance(t, S.EquationsOfMotion)]
            active = list(dict.fromkeys(c for t in eom for c in t.contacts))
            for name in active:
                c = spec.contact(name)
                corners = np.asarray(c.corners, dtype=float)
                normal = np.asarray(c.unit_normal()) if isinstance(c, S.PointContact) else None
                info = ContactInfo(name, c.frame, corners, c.mu, c.min_force, start, wrench_contact(spec, name), normal)
                self.contacts[name] = info
                doc = (f"world-frame force [N] and moment about the frame origin [N m] of {name}" if info.wrench
                       else f"world-frame force at the point {name} [N]" if info.point
                       else f"world-frame forces at the {len(corners)} corners of {name} [N]")
                self.variables.append(Variable(f"f_{name}", start, info.size, doc))
                start += info.size
            self.n = start

    # -- parameters -------------------------------------------------------------------
    def param(self, name: str, rows: int, cols: int, record: TickInput, doc: str) -> ca.SX:
        """Register (once) and return the symbol of a parameter filled from ``record``."""
        if name in self.params:
            slot, sym = self.params[name]
            if (slot.rows, slot.cols, slot.input) != (rows, cols, record):
                raise LoweringError(self.spec.loc, f"parameter {name} declared twice with different inputs "
                                    f"({slot.input.describe()}, {record.describe()})")
            return sym
        sym = ca.SX.sym(name, rows, cols)
        self.params[name] = (ParamSlot(name, rows, cols, record, doc), sym)
        return sym

    # -- skin ------------------------------------------------------------------------
    def readings(self, group: str) -> ca.SX:
        """The distances read by a sensor group's cells [m] (n_cells × 1), +inf when nothing is seen."""
        cells = self.cells[group]
        return self.param(f"d_{group}", len(cells), 1, R.SensorReadings(group),
                          f"distances read by the {len(cells)} cells of {group} [m], +inf when nothing is seen")

    def separation(self, groups) -> ca.SX:
        """The smallest reading of the sensor groups [m], each cell's range when it sees nothing
        (beyond its range a cell knows nothing, so the range is the most it can vouch for)."""
        values = []
        for group in groups:
            d = self.readings(group)
            values += [ca.fmin(d[c.index], c.range) for c in self.cells[group]]
        return ca.mmin(ca.vertcat(*values))

    # -- joints -----------------------------------------------------------------------
    def joint_indices(self, patterns) -> list[int]:
        """Indices (among actuated joints) matching any of the fnmatch patterns."""
        names = self.robot.joints
        return [i for i, n in enumerate(names) if any(fnmatch.fnmatchcase(n, p) for p in patterns)]

    def v_index(self, actuated: int) -> int:
        """Index in v of an actuated joint."""
        return self.robot.base_nv + actuated

    def joint_position(self, actuated: int) -> ca.SX:
        """Position of an actuated joint [rad or m] as an expression of q (a continuous joint's
        angle is atan2 of its (cos, sin) entries)."""
        i = int(self.robot.joint_iq[actuated])
        if self.robot.continuous[actuated]:
            return ca.atan2(self.q[i + 1], self.q[i])
        return self.q[i]

    def joint_error(self, actuated: int, reference) -> ca.SX:
        """Joint position minus a reference [rad or m]; wrapped into (−π, π] for continuous joints."""
        e = self.joint_position(actuated) - reference
        if self.robot.continuous[actuated]:
            return ca.atan2(ca.sin(e), ca.cos(e))
        return e

    def select(self, indices: list[int]) -> ca.DM:
        """Selection matrix (len(indices) × nv) of actuated joints."""
        S_ = np.zeros((len(indices), self.nv))
        for r, i in enumerate(indices):
            S_[r, self.v_index(i)] = 1.0
        return ca.DM(S_)

    def on_v(self, J: ca.SX) -> ca.SX:
        """Embed an (m × nv) matrix acting on v/v̇ into an (m × n) matrix acting on x."""
        if self.n == self.nv:
            return J
        return ca.horzcat(J, ca.SX.zeros(J.shape[0], self.n - self.nv))

    # -- gains ------------------------------------------------------------------------
    def gains(self, task) -> tuple[float, float]:
        """(kp, kd) for torque mode (kd defaults to 2·sqrt(kp))."""
        kp = task.kp
        kd = task.kd if task.kd is not None else 2.0 * float(np.sqrt(kp))
        return kp, kd

    # -- dynamics terms (torque mode; filled by the runtime from pinocchio) ------------
    def model_M(self) -> ca.SX:
        """M(q), symmetric, from the parameter's upper triangle (what pinocchio's CRBA fills): the
        runtime passes pinocchio's matrix as it is, without mirroring it every tick."""
        P = self.param("M", self.nv, self.nv, R.ModelTerm("M"), "joint-space mass matrix M(q), upper triangle read")
        return ca.triu(P) + ca.triu(P, False).T

    def model_h(self) -> ca.SX:
        return self.param("h", self.nv, 1, R.ModelTerm("h"), "bias forces h(q, v) = C v + g")

    def model_g(self) -> ca.SX:
        """g(q) [N m] (nv): the generalized gravity torques alone."""
        return self.param("g", self.nv, 1, R.ModelTerm("g"), "gravity torques g(q)")

    def joint_jacobians(self) -> ca.SX:
        """Torque mode: the joints' world Jacobians (6 × nv; column k the spatial velocity at the
        world origin, linear then angular, per unit v_k), pinocchio's data.J."""
        return self.param("J_joints", 6, self.nv, R.ModelTerm("J_joints"),
                          "joint Jacobian columns, world (spatial velocity at the world origin per unit v_k)")

    def moving_dofs(self, joint: int) -> set[int]:
        """Indices in v of the dofs that move pinocchio joint ``joint``'s body (and the frames on it):
        those of the joints on its chain from the root."""
        model = self.robot.model
        moving = set()
        for j in model.supports[joint]:
            if j > 0:
                moving.update(range(model.joints[j].idx_v, model.joints[j].idx_v + model.joints[j].nv))
        return moving

    def frame_jacobian(self, frame: str, p: ca.SX) -> ca.SX:
        """Torque mode: the frame's Jacobian (6 × nv; linear, angular; world-aligned at the frame's
        origin, pinocchio's LOCAL_WORLD_ALIGNED) from the joints' world Jacobians (``J_joints``:
        pinocchio's data.J, which the tick's CRBA fills) and the frame's position ``p`` (3, world,
        the caller's parameter of it): column k is
        (J_lin,k + J_ang,k × p, J_ang,k) for a dof on the frame's chain and a structural zero for the
        others, which do not move it — so the rows never multiply them, and the Cholesky factor of
        an objective built on them (:mod:`lexstack.compiler.ldp`) has no fill there. Both inputs are
        read in place, where pinocchio keeps them."""
        Jw = self.joint_jacobians()
        moving = self.moving_dofs(self.robot.model.frames[self.robot.frame_id(frame)].parentJoint)
        columns = []
        for c in range(self.nv):
            if c in moving:
                lin, ang = Jw[:3, c], Jw[3:, c]
                columns.append(ca.vertcat(lin + ca.cross(ang, p), ang))
            else:
                columns.append(ca.SX(6, 1))
        return ca.horzcat(*columns)

    def contact_terms(self, name: str):
        """(J6 (6×nv), dJ6v (6), R (3×3 world from contact frame), p (3)) of a contact frame."""
        frame = self.spec.contact(name).frame
        p = self._contact_position(name)
        return (self.frame_jacobian(frame, p),
                self.param(f"{name}_dJv", 6, 1, R.FrameQuantity(frame, "dJv"), f"J̇v of {name}, world-aligned"),
                self._contact_rotation(name),
                p)

    def contact_pose(self, name: str):
        """(p (3) [m], R (3×3 world from contact frame)) of a contact frame: the parameters
        :meth:`contact_terms` reads, without its Jacobian."""
        return self._contact_position(name), self._contact_rotation(name)

    def _contact_position(self, name: str) -> ca.SX:
        frame = self.spec.contact(name).frame
        return self.param(f"{name}_p", 3, 1, R.FrameQuantity(frame, "p"), f"position of {name}, world, m")

    def _contact_rotation(self, name: str) -> ca.SX:
        frame = self.spec.contact(name).frame
        return self.param(f"{name}_R", 3, 3, R.FrameQuantity(frame, "R"), f"rotation of {name}")

    def contact_axes(self, name: str):
        """(t1, t2, n) of a contact, world frame (3-vectors): a sole's frame axes x, y, z; for a point
        contact its surface normal n and two tangents t1 = normalised (e × n) for the world axis e
        least aligned with n, t2 = n × t1 (constants)."""
        info = self.contacts.get(name)
        if info is not None and info.point:
            n = info.normal
            e = np.eye(3)[int(np.argmin(np.abs(n)))]
            t1 = np.cross(e, n)
            t1 /= np.linalg.norm(t1)
            t2 = np.cross(n, t1)
            return ca.DM(t1), ca.DM(t2), ca.DM(n)
        _, _, R, _ = self.contact_terms(name)
        return R[:, 0], R[:, 1], R[:, 2]

    def contact_pose_at_start(self, name: str):
        """(p0 (3), R0 (3×3)) of a contact frame at reset, world."""
        frame = self.spec.contact(name).frame
        return (self.param(f"{name}_p0", 3, 1, R.FrameQuantity(frame, "p0"), f"position of {name} at start, world, m"),
                self.param(f"{name}_R0", 3, 3, R.FrameQuantity(frame, "R0"), f"rotation of {name} at start"))

    def forces(self, name: str) -> ca.SX:
        """Selection of the contact's force entries in x, as a (size × n) matrix: its wrench (6)
        or its corner forces (3 per corner), see :class:`ContactInfo`."""
        info = self.contacts[name]
        k = info.size
        S_ = np.zeros((k, self.n))
        S_[:, info.force_start: info.force_start + k] = np.eye(k)
        return ca.DM(S_)

    def contact_wrench(self, name: str) -> tuple[ca.SX, ca.SX]:
        """The contact's total force F and its moment Mo about the contact frame's origin (world
        frame), each as a (3 × n) matrix acting on x, whichever way its forces are held."""
        info = self.contacts[name]
        Fx = self.forces(name)
        if info.wrench:
            return Fx[:3, :], Fx[3:, :]
        _, _, R, _ = self.contact_terms(name)
        total = ca.SX.zeros(3, self.n)
        moment = ca.SX.zeros(3, self.n)
        for k, c in enumerate(info.corners):
            Fk = Fx[3 * k: 3 * k + 3, :]
            total += Fk
            moment += skew(R @ ca.DM(c.reshape(3, 1))) @ Fk
        return total, moment

    def frame_terms(self, frame: str):
        """Torque mode frame quantities from the runtime: (p, R, J6, dJ6v), world-aligned."""
        p = self.param(f"frame_{frame}_p", 3, 1, R.FrameQuantity(frame, "p"), f"position of {frame}, world, m")
        return (p,
                self.param(f"frame_{frame}_R", 3, 3, R.FrameQuantity(frame, "R"), f"rotation of {frame}"),
                self.frame_jacobian(frame, p),
                self.param(f"frame_{frame}_dJv", 6, 1, R.FrameQuantity(frame, "dJv"), f"J̇v of {frame}"))

    def com_terms(self):
        """Torque mode CoM quantities: (c (3), J_com (3×nv), dJcom_v (3)), world frame."""
        return (self.param("com", 3, 1, R.ModelTerm("com"), "centre of mass, world, m"),
                self.param("J_com", 3, self.nv, R.ModelTerm("J_com"), "CoM Jacobian"),
                self.param("dJcom_v", 3, 1, R.ModelTerm("dJcom_v"), "CoM J̇v"))

    def target_position(self, target: str, frame: str | None) -> ca.SX:
        """Position (3×1, world, m) of a frame target that ``frame`` is driven to."""
        return self.param(f"target_{target}_p", 3, 1, R.TargetPose(target, frame, "p"),
                          f"target position '{target}', world, m")

    def target_rotation(self, target: str, frame: str) -> ca.SX:
        """Rotation (3×3, world from target) of a frame target that ``frame`` is driven to."""
        return self.param(f"target_{target}_R", 3, 3, R.TargetPose(target, frame, "R"),
                          f"target rotation '{target}', world from frame")


def weighted(rows: Rows, weight: float) -> Rows:
    """Scale rows by sqrt(weight): the level then minimises weight · violation²."""
    if weight == 1.0:
        return rows
    s = float(np.sqrt(weight))
    return Rows(rows.A * s, rows.lb * s, rows.ub * s, rows.eq, rows.names)

