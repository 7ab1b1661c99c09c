"""What a tick needs: the typed input records behind the compiled function's parameters.

Every parameter of a compiled stack holds one :class:`TickInput` — a small frozen record
that a task family declares when it lowers its rows (a frame's Jacobian, a contact's pose
at start, the support polygon, the uncertain links...). The record carries everything
needed to compute its value each tick from the robot state, the sensor readings, the
references and the controller's model (:class:`TickState`), so the runtime never parses
names or keeps side tables. Records are serialised only by a compiled stack's save/load.

Frames: world-aligned Jacobians (pinocchio ``LOCAL_WORLD_ALIGNED``); J̇v is the classical
acceleration of the frame at v̇ = 0.
"""
from __future__ import annotations

import abc
import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin


class TickState:
    """One tick's numeric context: state, sensor readings, references, the controller's model
    and data (kinematics and dynamics already computed), and what is fixed at reset."""

    __slots__ = ("q", "v", "sensors", "refs", "targets", "M", "model", "data", "frame_ids", "initial_pose",
                 "com_initial", "cache", "memo", "previous", "run", "commands")

    def __init__(self, q, v, sensors, refs, targets, M, model, data, frame_ids, initial_pose, com_initial, memo,
                 previous=None, run=None, commands=None):
        self.q, self.v, self.sensors, self.refs, self.targets, self.M = q, v, sensors, refs, targets, M
        self.model, self.data, self.frame_ids = model, data, frame_ids
        self.initial_pose, self.com_initial = initial_pose, com_initial
        self.cache: dict = {}           # shared by the records of this tick
        self.memo = memo                # kept across ticks (reset with the controller model)
        self.previous = previous        # the decision vector x of the last solved tick, or None
        self.run = run if run is not None else {}   # kept across the ticks of one run (cleared at reset)
        self.commands = commands        # the last joint commands sent, newest first (velocity mode), or None


def frame_pose(t: TickState, fid: int) -> tuple[np.ndarray, np.ndarray]:
    """A frame's world position [m] and rotation this tick, read from pinocchio once per tick
    (each read converts to numpy) and shared by the records that use them."""
    key = ("pose", fid)
    pose = t.cache.get(key)
    if pose is None:
        M = t.data.oMf[fid]
        pose = t.cache[key] = (M.translation, M.rotation)
    return pose


@dataclass(frozen=True)
class TickInput(abc.ABC):
    """Base of the records; ``value`` returns an array of the parameter's shape (or one that
    ravels to it in column-major order)."""

    @abc.abstractmethod
    def value(self, t: TickState) -> np.ndarray:
        """This tick's value of the parameter."""

    def frames_read(self) -> tuple[str, ...]:
        """Frames whose placement this record reads (the runtime resolves their ids once)."""
        return ()

    def fixed_in_run(self) -> bool:
        """Whether the value is the same on every tick from one reset to the next (and while the
        controller model stays): such a parameter is filled once per run, not every tick."""
        return False

    def reader(self, frame_ids: dict[str, int]):
        """A function of the TickState giving :meth:`value`, with what does not change from tick to
        tick (which quantity, the frame id) decided once: what the runtime calls every tick."""
        return self.value

    def in_place(self) -> bool:
        """Whether, in torque mode, the value is an array of pinocchio's data that the tick's
        rigid-body passes (:class:`~lexstack.compiler.inputs.TickInputs`) update in place every tick:
        then the compiled function may read it where it lies instead of a copy."""
        return False

    def describe(self) -> str:
        fields = ", ".join(f"{f.name}={getattr(self, f.name)!r}" for f in dataclasses.fields(self)
                           if f.name not in ("corners",))
        return f"{type(self).__name__}({fields})"

    def to_json(self) -> dict:
        return {"type": type(self).__name__, **{k: _jsonable(v) for k, v in dataclasses.asdict(self).items()}}


def _jsonable(v):
    if isinstance(v, tuple):
        return [_jsonable(x) for x in v]
    return v


def _tupled(v):
    if isinstance(v, list):
        return tuple(_tupled(x) for x in v)
    return v


@dataclass(frozen=True)
class StateInput(TickInput):
    """``q`` (nq) or ``v`` (nv), pinocchio order."""

    what: str

    def value(self, t):
        return t.q if self.what == "q" else t.v


@dataclass(frozen=True)
class SensorReadings(TickInput):
    """The distances of one skin sensor group, one per cell [m], +inf when nothing is seen."""

    group: str

    def value(self, t):
        return t.sensors[self.group]


@dataclass(frozen=True)
class JointReference(TickInput):
    """A joint reference's position (``what`` = q) [rad] or velocity (v) [rad/s]."""

    reference: str
    what: str

    def value(self, t):
        q, v = t.refs[self.reference]
        return q if self.what == "q" else v


@dataclass(frozen=True)
class TargetPose(TickInput):
    """A frame target's world position (``what`` = p) [m] or rotation (R); ``frame`` is the
    frame the task drives there, None for the CoM (a relative target is an offset from the
    frame's pose at start)."""

    target: str
    frame: str | None
    what: str

    def value(self, t):
        p, R = t.targets[self.target]
        return p if self.what == "p" else R


@dataclass(frozen=True)
class InitialCom(TickInput):
    """The centre of mass at reset, world frame [m]."""

    def fixed_in_run(self):
        return True

    def value(self, t):
        return t.com_initial


@dataclass(frozen=True)
class ModelTerm(TickInput):
    """A dynamics term of the controller's model: ``M`` (nv×nv, only its upper triangle is filled),
    ``h`` = C v + g (nv), ``g`` the gravity torques alone (nv), ``com`` (3),
    ``J_com`` (3×nv), ``dJcom_v`` (3), world frame; ``J_joints`` (6×nv), column k the spatial
    velocity (at the world origin, world axes) that unit v_k gives every joint it moves, and its
    time variation ``dJ_joints`` (6×nv)."""

    what: str

    def value(self, t):
        return self.reader(t.frame_ids)(t)

    def in_place(self):
        # the CRBA's M and joint Jacobians, nonlinear effects, the CoM and its Jacobian; not the
        # J̇ terms, which are computed when first read
        return self.what in ("M", "h", "com", "J_com", "J_joints")

    def reader(self, frame_ids):
        read = _MODEL_TERMS.get(self.what)
        if read is None:
            raise ValueError(f"unknown model term '{self.what}'")
        return read


def _joint_jacobians_rate(t: TickState) -> np.ndarray:
    if "dJ_joints" not in t.cache:
        pin.computeJointJacobiansTimeVariation(t.model, t.data, t.q, t.v)
        t.cache["dJ_joints"] = True
    return t.data.dJ


def _com_acceleration_at_rest(t: TickState) -> np.ndarray:
    # computeAllTerms leaves the joints' accelerations at v̇ = 0 in data but not the CoM's (acom
    # stays 0): the CoM's is computed from them (under a µs, no new kinematics pass)
    if "dJcom_v" not in t.cache:
        pin.centerOfMass(t.model, t.data, pin.KinematicLevel.ACCELERATION, False)
        t.cache["dJcom_v"] = t.data.acom[0].copy()
    return t.cache["dJcom_v"]


def _gravity_torques(t: TickState) -> np.ndarray:
    # its own pinocchio data: the gravity pass (RNEA at v = 0, v̇ = 0) would overwrite the joint
    # velocities and accelerations in the tick's data that other records read
    if "g" not in t.cache:
        scratch = t.memo.get("gravity_data")
        if scratch is None:
            scratch = t.memo["gravity_data"] = t.model.createData()
        t.cache["g"] = pin.computeGeneralizedGravity(t.model, scratch, t.q)
    return t.cache["g"]


#: ModelTerm.what -> its reader (the data's terms after the tick's computeAllTerms)
_MODEL_TERMS = {
    "M": lambda t: t.M,
    "h": lambda t: t.data.nle,
    "g": _gravity_torques,
    "com": lambda t: t.data.com[0],
    "J_com": lambda t: t.data.Jcom,
    "J_joints": lambda t: t.data.J,
    "dJ_joints": _joint_jacobians_rate,
    "dJcom_v": _com_acceleration_at_rest,
}


@dataclass(frozen=True)
class FrameQuantity(TickInput):
    """A frame's world position ``p`` [m], rotation ``R``, Jacobian ``J`` (6×nv, world-aligned),
    ``dJv`` (6) now; or its position ``p0`` / rotation ``R0`` at reset."""

    frame: str
    what: str

    def frames_read(self):
        return (self.frame,)

    def fixed_in_run(self):
        return self.what in ("p0", "R0")

    def in_place(self):
        return self.what in ("p", "R")         # pinocchio's frame placements, updated by the tick

    def value(self, t):
        return self.reader(t.frame_ids)(t)

    def reader(self, frame_ids):
        what, frame = self.what, self.frame
        if what == "p0":
            return lambda t: t.initial_pose[frame][0]
        if what == "R0":
            return lambda t: t.initial_pose[frame][1]
        fid = frame_ids[frame]
        if what == "p":
            return lambda t: frame_pose(t, fid)[0]
        if what == "R":
            return lambda t: frame_pose(t, fid)[1]
        if what == "J":
            return lambda t: pin.getFrameJacobian(t.model, t.data, fid, pin.LOCAL_WORLD_ALIGNED)
        # a Motion's vector is (linear, angular), the order of the rows' J̇v
        return lambda t: pin.getFrameClassicalAcceleration(t.model, t.data, fid, pin.LOCAL_WORLD_ALIGNED).vector


@dataclass(frozen=True)
class UncertainLinks(TickInput):
    """For a robust capture-point task, per uncertain link (pinocchio ``joints``), from the
    controller's model: masses ``m`` (1×L) [kg], CoMs ``c`` (3×L, link frame) [m], and the mass
    of the links without uncertainty ``certain_m`` [kg]. (The links' placements are forward
    kinematics inside the compiled function.) Constant until the controller model changes."""

    label: str
    joints: tuple[int, ...]
    what: str

    def fixed_in_run(self):
        return True

    def value(self, t):
        key = ("links", self.label)
        memo = t.memo.get(key)
        if memo is None:
            masses = np.array([t.model.inertias[j].mass for j in self.joints])
            levers = np.array([np.asarray(t.model.inertias[j].lever) for j in self.joints]).reshape(-1, 3)
            total = float(sum(i.mass for i in t.model.inertias))
            memo = t.memo[key] = {"m": masses, "c": levers.T.copy(), "certain_m": np.array([total - masses.sum()])}
        return memo[self.what]


@dataclass(frozen=True)
class PreviousSolution(TickInput):
    """``size`` entries of the last solved tick's decision vector x from ``start`` (e.g. its v̇);
    zeros on the first tick after a reset and after a tick that solved nothing."""

    start: int
    size: int

    def value(self, t):
        if t.previous is None:
            return np.zeros(self.size)
        return t.previous[self.start: self.start + self.size]


@dataclass(frozen=True)
class LastCommand(TickInput):
    """The joint command sent ``back`` ticks ago (1: the last one), (n_act,): velocities [rad/s] in
    velocity mode, torques [N m] in torque mode; what the robot received, the fallback's command
    included. The controller starts a run with what the robot follows then (by default: the
    state's joint velocities; the gravity torques of its model); without a controller keeping
    them, the state's joint velocities now (velocity mode) or zeros (torque mode)."""

    back: int
    size: int

    def value(self, t):
        if t.commands is None or len(t.commands) < self.back:
            return t.v[len(t.v) - self.size:] if t.M is None else np.zeros(self.size)
        return t.commands[self.back - 1]


@dataclass(frozen=True)
class ObstacleApproach(TickInput):
    """Per cell of a skin group, the rate [m/s] at which the obstacle it sees approaches by its own
    motion (≤ 0; 0 when it recedes or nothing is seen): the change of the reading since the last
    tick that the robot's motion does not explain, (d_k − d_(k−1))/dt + nᵀ v_cell, with n the cell's
    outward normal and v_cell its velocity (world frame) now; a reading that fell by less than
    ``band`` (what the group's declared noise alone can do) counts as unchanged, one that fell by more
    as fallen by that much less. A cell that starts seeing something has no previous reading: its
    obstacle is assumed to approach at ``assumed_speed`` — unless the return, as read before the
    controller took it ``margin`` nearer, lies within ``band`` of the cell's range: what noise alone
    can make of a surface at the range's edge (a new return from farther in is assumed to approach).

    ``cells``: (link, position in the link frame [m], unit normal in the link frame, range [m]) per
    cell; ``dt``: the control period [s]."""

    group: str
    cells: tuple
    assumed_speed: float
    dt: float
    #: how much two successive readings of a cell may differ by noise alone [m] (the group's declared
    #: noise: sigmas · σ · √2); a change within it is no approach
    band: float = 0.0
    #: how much nearer the controller takes every return of the group before this record reads it [m]
    #: (its declared noise and lag: runtime/skin_hold.py ``nearer``)
    margin: float = 0.0

    def frames_read(self):
        return tuple(sorted({c[0] for c in self.cells}))

    def value(self, t):
        d = np.asarray(t.sensors[self.group], dtype=float)
        key = ("obstacle_readings", self.group)
        previous = t.run.get(key)
        t.run[key] = d.copy()
        rates = np.zeros(len(self.cells))
        seen = [i for i, c in enumerate(self.cells) if d[i] < c[3]]
        if not seen:
            return rates
        if "kinematics_qv" not in t.cache:
            pin.forwardKinematics(t.model, t.data, t.q, t.v)
            pin.updateFramePlacements(t.model, t.data)
            t.cache["kinematics_qv"] = True
        links: dict[str, tuple] = {}          # per link: rotation, linear and angular velocity (world)
        for i in seen:
            link, position, normal, reach = self.cells[i]
            if previous is None or not previous[i] < reach:
                # a new return: from the range's edge by noise alone, or an obstacle coming in
                rates[i] = 0.0 if reach - (d[i] + self.margin) <= self.band else -self.assumed_speed
                continue
            if link not in links:
                fid = t.frame_ids[link]
                twist = pin.getFrameVelocity(t.model, t.data, fid, pin.LOCAL_WORLD_ALIGNED)
                links[link] = (t.data.oMf[fid].rotation, twist.linear, twist.angular)
            R, linear, angular = links[link]
            v_cell = linear + np.cross(angular, R @ np.asarray(position))
            change = d[i] - previous[i]
            change = min(0.0, change + self.band) if change < 0 else change
            rates[i] = min(0.0, change / self.dt + float((R @ np.asarray(normal)) @ v_cell))
        return rates


RECORDS = {cls.__name__: cls for cls in (StateInput, SensorReadings, JointReference, TargetPose, InitialCom,
                                         ModelTerm, FrameQuantity, UncertainLinks,
                                         PreviousSolution, LastCommand, ObstacleApproach)}


def record_from_json(data: dict) -> TickInput:
    """The record :meth:`TickInput.to_json` wrote."""
    fields = dict(data)
    cls = RECORDS[fields.pop("type")]
    return cls(**{k: _tupled(v) for k, v in fields.items()})


COLLINEAR = 1e-14   # [m²] a cross product of hull edges this small is a straight line (see _hull_chain)


def _hull_chain(points_xy) -> list[tuple[float, float]]:
    """The convex hull of ``points_xy`` (k×2 array, or a list of rows [x, y, ...]) as a closed
    chain: its vertices counter-clockwise from the lowest-x (then lowest-y) point, collinear points
    dropped, then that first vertex again (Andrew's monotone chain, on Python floats and without a
    call per turn: a foot's few corners take a few microseconds that way, every tick). One point
    gives that point alone."""
    # on a 1e-12 m grid so that corners equal up to round-off are one point (rows of more than two
    # entries, a list of (x, y, z) corners, are read as their first two); round(x * 1e12) rather
    # than round(x, 12), which formats the number and costs ~1.5 µs a call
    rows = points_xy if isinstance(points_xy, list) else np.asarray(points_xy, dtype=float).tolist()
    pts = [(qx * 1e-12, qy * 1e-12) for qx, qy in sorted({(round(p[0] * 1e12), round(p[1] * 1e12)) for p in rows})]
    # a turn smaller than COLLINEAR [m²] is none: corners on one line (two feet side by side) differ
    # from exact collinearity by the round-off of their coordinates, and must still be dropped
    chains = []
    for order in (pts, pts[::-1]):
        chain: list[tuple[float, float]] = []
        for p in order:
            px, py = p
            while len(chain) >= 2:
                ox, oy = chain[-2]
                ax, ay = chain[-1]
                if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > COLLINEAR:
                    break
                del chain[-1]
            chain.append(p)
        chains.append(chain)
    lower, upper = chains
    return lower[:-1] + upper


def convex_hull(points_xy: np.ndarray) -> np.ndarray:
    """Vertices (h×2) of the convex hull of ``points_xy`` (k×2), counter-clockwise from the
    lowest-x (then lowest-y) point, collinear points dropped; none for a single point."""
    return np.array(_hull_chain(points_xy)[:-1]).reshape(-1, 2)


def support_polygon(points_xy, margin: float, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes B x ≤ b (outward unit normals) of the convex hull of ``points_xy`` (k×2 array, m,
    or a list of rows [x, y, ...]), shrunk by ``margin`` [m], padded to ``rows`` with (0, +inf).
    Row i is the hull edge from vertex i to vertex i + 1 (see :func:`convex_hull`); edges past
    ``rows`` are left out."""
    chain = _hull_chain(points_xy)
    normals, offsets = [], []
    for (x0, y0), (x1, y1) in zip(chain[:rows], chain[1:rows + 1]):
        nx, ny = y1 - y0, x0 - x1                   # outward for a counter-clockwise hull
        norm = math.hypot(nx, ny)
        if norm < 1e-12:
            normals += (0.0, 0.0)
            offsets.append(math.inf)
            continue
        nx, ny = nx / norm, ny / norm
        normals += (nx, ny)
        offsets.append(nx * x0 + ny * y0 - margin)
    pad = rows - len(offsets)
    B = np.array(normals + [0.0, 0.0] * pad).reshape(rows, 2)
    b = np.array(offsets + [math.inf] * pad)
    return B, b
