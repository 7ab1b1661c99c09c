"""Typed, frozen nodes of a controller spec. Both front-ends produce a :class:`Spec`.

All quantities are SI floats (m, rad, s, /s, /s^2, N, N m, kg; fractions as 0..1).
Positions (``loc``, ``field_locs``) are kept for error messages but never take part
in equality, so a spec read from text equals the same spec read from YAML.

Frames: unless stated otherwise, a vector attached to a link is expressed in that
link's frame (the pinocchio/URDF body frame); targets are in the world frame.
"""
from __future__ import annotations

import math

from dataclasses import dataclass
from typing import ClassVar

from . import units as u
from .schema import Node, param

# =========================================================================================
# robot and control
# =========================================================================================


@dataclass(frozen=True)
class Robot(Node):
    """The robot model: an example-robot-data name, or a URDF / MJCF file."""

    KIND = "robot"
    model: str | None = param("name", "example-robot-data model name (ur5, talos)", positional=True, default=None)
    urdf: str | None = param("string", "path to a URDF file (relative to the spec file)", default=None)
    mjcf: str | None = param("string", "path to an MJCF file (relative to the spec file)", default=None)
    srdf: str | None = param("string", "path to an SRDF file with reference postures", default=None)
    base: str = param("choice", "fixed or floating base", choices=("fixed", "floating"), default="fixed")


@dataclass(frozen=True)
class Control(Node):
    """How the controller commands the robot and how often."""

    KIND = "control"
    mode: str = param("choice", "velocity (kinematic stack, q̇ command) or torque (dynamic stack, τ command)",
                      choices=("velocity", "torque"), positional=True)
    dt: float = param("quantity", "control period (10 µs to 1 s)", dim=u.TIME, minimum=1e-5, maximum=1.0,
                      example="10 ms")
    damping: float = param("quantity", "regularisation weight on the decision variables in the last level",
                           minimum=0.0, default=1e-8)


# =========================================================================================
# sensors
# =========================================================================================


@dataclass(frozen=True)
class SensorGroup(Node):
    """Base of proximity-sensor declarations. ``name`` comes from the declaration."""

    name: str = ""
    range: float = param("quantity", "maximum distance the sensor measures", dim=u.LENGTH, minimum=0.0,
                         exclusive_minimum=True, example="6 cm")
    rays: int = param("int", "rays per cell modelling the IR cone (1 = a single ray along the normal)",
                      minimum=1, maximum=64, default=1)
    cone: float = param("quantity", "half-angle of the IR cone when rays > 1", dim=u.ANGLE, minimum=0.0,
                        maximum=1.5, default=0.0, example="15 deg")
    hold: float = param("quantity", "how long a lost return is held: a cell that reads nothing sooner after a "
                        "return than its obstacle could have left the range at 'approach' keeps that return, "
                        "nearer by 'approach' x the time since; held longer, it is a sensor fault (the fallback). "
                        "0: every reading as it comes", dim=u.TIME, minimum=0.0, maximum=1.0, default=0.0,
                        example="50 ms")
    approach: float = param("quantity", "the fastest an obstacle moves relative to a cell (for 'hold' and 'lag')",
                            dim=u.SPEED, minimum=0.0, exclusive_minimum=True, maximum=100.0, default=0.5,
                            example="0.5 m/s")
    noise: float = param("quantity", "the cells' reading noise, one standard deviation: every return is taken "
                         "nearer by 'sigmas' x noise before the rows read it (0: readings are exact)",
                         dim=u.LENGTH, minimum=0.0, maximum=0.1, default=0.0, example="3 mm")
    sigmas: float = param("quantity", "how many standard deviations of 'noise' a return is taken nearer by",
                          minimum=0.0, maximum=10.0, default=2.0)
    lag: float = param("quantity", "how late the cells' readings arrive: every return is also taken nearer by "
                       "'approach' x lag, as far as an obstacle can have come since it was read",
                       dim=u.TIME, minimum=0.0, maximum=1.0, default=0.0, example="20 ms")
    release: str = param("choice", "when a lost return is believed gone (with 'hold'): 'cautious' once even its "
                         "nearest plausible distance (the return less the noise and lag margin) could have left "
                         "the range at 'approach', 'plausible' once its farthest could have (the return plus "
                         "that margin): fewer held returns and faults from a surface at the range's edge, at the "
                         "cost of believing a lost return within the margin of the range gone",
                         choices=("cautious", "plausible"), default="cautious")

    def margin(self) -> float:
        """How much nearer every return is taken [m]: sigmas · noise + approach · lag."""
        return self.sigmas * self.noise + self.approach * self.lag


@dataclass(frozen=True)
class ProximityRing(SensorGroup):
    """``cells`` cells evenly spaced on a circle around a link axis.

    The ring is centred on the link axis at distance ``at`` from the link origin; each
    cell sits at ``radius`` from the axis with its normal pointing radially outwards.
    """

    KIND = "proximity_ring"
    link: str = param("name", "link carrying the ring", refers="link")
    cells: int = param("int", "number of cells", minimum=1, maximum=10000)
    radius: float = param("quantity", "distance of the cells from the link axis", dim=u.LENGTH, minimum=0.0,
                          exclusive_minimum=True, example="6 cm")
    at: float = param("quantity", "position of the ring along the axis from the link origin", dim=u.LENGTH,
                      default=0.0, example="20 cm")
    axis: str = param("choice", "link axis the ring goes around", choices=("x", "y", "z"), default="z")
    phase: float = param("quantity", "angle of the first cell around the axis", dim=u.ANGLE, default=0.0)


@dataclass(frozen=True)
class LinkCover(SensorGroup):
    """Exactly ``cells`` cells spread evenly over the collision surfaces of ``links`` (≥ 1 per link, by area)."""

    KIND = "link_cover"
    links: tuple[str, ...] = param("names", "links to cover", refers="link")
    cells: int = param("int", "total number of cells", minimum=1, maximum=100000)
    offset: float = param("quantity", "distance of the cells outside the surface", dim=u.LENGTH, minimum=0.0,
                          default=0.002)
    seed: int = param("int", "seed of the cell placement", minimum=0, default=0)


@dataclass(frozen=True)
class Cell(Node):
    """One explicit skin cell: position and outward normal in the link frame."""

    KIND = "cell"
    link: str = param("name", "link carrying the cell", positional=True, refers="link")
    position: tuple[float, ...] = param("vec", "cell position in the link frame", dim=u.LENGTH, length=3)
    normal: tuple[float, ...] = param("vec", "outward normal in the link frame (normalised)", length=3)


@dataclass(frozen=True)
class CellList(SensorGroup):
    """Explicitly placed cells."""

    KIND = "cell_list"
    cells: tuple[Cell, ...] = param("nodes", "the cells", node_types=(Cell,), positional=True)


SENSOR_KINDS = (ProximityRing, LinkCover, CellList)

# =========================================================================================
# contacts and uncertainty
# =========================================================================================


@dataclass(frozen=True)
class Sole(Node):
    """A rigid planar contact: corner points in the contact frame, Coulomb friction ``mu``."""

    KIND = "sole"
    name: str = ""
    frame: str = param("name", "link of the contact surface (z along the surface normal)", refers="link")
    corners: tuple[tuple[float, ...], ...] = param("vecs", "contact points in the frame (within 10 m of it)",
                                                   dim=u.LENGTH, length=3, minimum=-10.0, maximum=10.0)
    mu: float = param("quantity", "friction coefficient", minimum=0.0, exclusive_minimum=True, maximum=10.0)
    min_force: float = param("quantity", "minimum normal force per corner", dim=u.FORCE, minimum=0.0,
                             default=0.0)
    kp: float = param("quantity", "stiffness holding the contact frame at its pose at start (drift correction)",
                      dim=u.STIFFNESS, minimum=0.0, default=0.0)
    kd: float = param("quantity", "damping of the contact frame's velocity (drift correction)", dim=u.RATE,
                      minimum=0.0, default=0.0)


@dataclass(frozen=True)
class PointContact(Node):
    """A point that touches the environment (a leg's foot): a 3-D force at the origin of ``frame``,
    in a friction pyramid about ``normal`` (the surface's normal, world frame), no moment. The point
    is held still (its acceleration is zero); the foot may turn about it."""

    KIND = "point_contact"
    name: str = ""
    frame: str = param("name", "link whose frame's origin is the contact point", refers="link")
    normal: tuple[float, ...] = param("vec", "normal of the touched surface, world frame (normalised)", length=3,
                                      default=(0.0, 0.0, 1.0))
    mu: float = param("quantity", "friction coefficient", minimum=0.0, exclusive_minimum=True, maximum=10.0)
    min_force: float = param("quantity", "minimum normal force", dim=u.FORCE, minimum=0.0, default=0.0)
    radius: float = param("quantity", "radius of the foot's ball in simulation (its centre is the frame origin)",
                          dim=u.LENGTH, minimum=0.0, exclusive_minimum=True, default=0.01)
    kp: float = param("quantity", "stiffness holding the point at its position at start (drift correction)",
                      dim=u.STIFFNESS, minimum=0.0, default=0.0)
    kd: float = param("quantity", "damping of the point's velocity (drift correction)", dim=u.RATE,
                      minimum=0.0, default=0.0)

    #: one corner, the frame origin: what the support polygon and the force layout read
    corners = ((0.0, 0.0, 0.0),)

    def unit_normal(self) -> tuple[float, float, float]:
        n = math.sqrt(sum(x * x for x in self.normal))
        return tuple(x / n for x in self.normal)


@dataclass(frozen=True)
class Polytope(Node):
    """Per-link inertial uncertainty, for the links whose names match ``links`` (fnmatch patterns).

    Either a box — mass within ±``mass`` of nominal and CoM within ±``com`` per axis of
    nominal (link frame) — or explicit CoM offsets ``vertices`` (link frame) combined with
    the mass interval.
    """

    KIND = "polytope"
    name: str = ""
    links: tuple[str, ...] = param("strings", "link name patterns, e.g. \"leg_*\"", positional=True)
    mass: float = param("quantity", "relative mass error bound", dim=u.FRACTION, minimum=0.0, maximum=0.99,
                        default=0.0, example="10 %")
    com: float = param("quantity", "CoM error bound per axis", dim=u.LENGTH, minimum=0.0, default=0.0,
                       example="10 mm")
    vertices: tuple[tuple[float, ...], ...] = param("vecs", "explicit CoM offsets (link frame) replacing the box",
                                                    dim=u.LENGTH, length=3, default=())


CONTACT_KINDS = (Sole, PointContact)
UNCERTAINTY_KINDS = (Polytope,)

# =========================================================================================
# references
# =========================================================================================


@dataclass(frozen=True)
class Waypoint(Node):
    """A joint configuration reached ``duration`` after the previous one (straight line): every
    actuated joint in model order (``q``), or some joints by name (``elbow_joint 60 deg``), the
    others keeping their value from the previous waypoint (the first: from the start)."""

    KIND = "waypoint"
    q: tuple[float, ...] = param("vec", "joint configuration (actuated joints, model order)", dim=u.ANGLE,
                                 positional=True, default=())
    joints: tuple[tuple[str, float], ...] = param("named", "values of joints by name, e.g. elbow_joint 60 deg",
                                                  dim=u.ANGLE, default=())
    duration: float = param("quantity", "time to reach it from the previous waypoint", dim=u.TIME, minimum=0.0,
                            default=0.0)


def waypoint_problems(waypoints) -> list[tuple[object, str]]:
    """(waypoint, message) for each waypoint that gives neither or both of q and joint names, and
    when the positional ones disagree on the number of joints."""
    out = [(w, "a waypoint needs either every joint's value (a list) or joint values by name, not both")
           for w in waypoints if bool(w.q) == bool(w.joints)]
    listed = [(i, w) for i, w in enumerate(waypoints) if w.q]
    if listed:
        i0, first = listed[0]
        for i, w in listed[1:]:
            if len(w.q) != len(first.q):
                out.append((w, f"waypoint {i} has {len(w.q)} joint values, waypoint {i0} has {len(first.q)}: "
                               f"every waypoint lists all joints (or names the ones it moves)"))
    return out


@dataclass(frozen=True)
class JointTrajectory(Node):
    """Joint waypoints joined by straight lines (thesis §2.3.3); a scenario may supply them."""

    KIND = "joint_trajectory"
    name: str = ""
    waypoints: tuple[Waypoint, ...] = param("nodes", "waypoints", node_types=(Waypoint,), positional=True,
                                            default=())


#: OMPL geometric planners a planned reference may use (spec word -> what it is)
PLANNERS = {"rrt_connect": "bidirectional RRT (RRT-Connect)", "rrt": "RRT", "rrt_star": "asymptotically optimal RRT*"}


@dataclass(frozen=True)
class JointCycle(JointTrajectory):
    """Waypoints visited in a loop, for ever (a pick-and-place cycle): a reference point moves from
    each waypoint to the next at ``speed`` and waits whenever the robot trails it by more than
    ``lead``; the next leg starts once the robot is within ``tolerance`` of the waypoint. Each return to
    the first waypoint counts as a cycle. A scenario may supply the waypoints."""

    KIND = "cycle"
    speed: float = param("quantity", "speed of the fastest joint along a leg", dim=u.ANGULAR_SPEED,
                         minimum=0.0, exclusive_minimum=True, default=0.3, example="0.3 rad/s")
    lead: float = param("quantity", "how far (largest joint) the reference may run ahead of the robot",
                        dim=u.ANGLE, minimum=0.0, exclusive_minimum=True, default=0.05, example="3 deg")
    tolerance: float = param("quantity", "a waypoint counts as reached within this (largest joint)", dim=u.ANGLE,
                             minimum=0.0, exclusive_minimum=True, default=0.01, example="0.5 deg")


@dataclass(frozen=True)
class PlannedTrajectory(JointCycle):
    """A joint trajectory that replans itself out of local minima. It starts as the straight
    waypoints (given here or by the scenario); when the tracking stalls — the joint distance to the
    goal has not shrunk by ``progress`` for ``stall`` seconds while a velocity-damper row is active —
    a global planner (OMPL) searches a joint-space path to the goal that keeps ``clearance`` from every
    point the skin has sensed so far, and that path becomes the reference. With ``ahead`` it also
    looks along the path it follows: a sensed point within ``clearance`` of the next ``ahead`` of it
    starts a query at once, before the dampers slow the arm. The levels above the tracking (joint
    limits, dampers) stay in force along it."""

    KIND = "planned"
    goal: tuple[float, ...] = param("vec", "joint goal (actuated joints, model order); default: the last waypoint",
                                    dim=u.ANGLE, default=())
    planner: str = param("choice", "OMPL planner", choices=tuple(PLANNERS), default="rrt_connect")
    stall: float = param("quantity", "replan after this long without progress while a damper row is active",
                         dim=u.TIME, minimum=0.0, exclusive_minimum=True, default=1.0, example="1 s")
    progress: float = param("quantity", "decrease of the joint distance to the goal (Euclidean) that counts as "
                            "progress", dim=u.ANGLE, minimum=0.0, exclusive_minimum=True, default=0.01,
                            example="0.5 deg")
    clearance: float = param("quantity", "distance the planned path keeps from every sensed point",
                             dim=u.LENGTH, minimum=0.0, default=0.03, example="3 cm")
    budget: float = param("quantity", "search effort of a planning query in each of its search boxes (0.5 rad "
                          "beyond the start and the goal, then pi/2), in nominal seconds: 10,000 state checks a "
                          "second (about what a UR5 check costs), so runs repeat whatever the machine's load",
                          dim=u.TIME, minimum=0.0, exclusive_minimum=True, default=1.0, example="1 s")
    seed: int = param("int", "planner random seed (runs are repeatable)", minimum=0, default=1)
    memory: float | None = param("quantity", "forget a sensed point not seen for this long (default: never; "
                                 "for obstacles that move away)", dim=u.TIME, minimum=0.0, exclusive_minimum=True,
                                 default=None, example="5 s")
    cycle: bool = param("bool", "visit the waypoints in a loop for ever (as cycle(...) does), replanning the leg "
                        "to the next waypoint on a stall", default=False)
    ahead: float = param("quantity", "also replan, without waiting for a stall, as soon as a sensed point comes within "
                         "the clearance of the next stretch of the path this long (largest joint); 0: only on a "
                         "stall", dim=u.ANGLE, minimum=0.0, default=0.0, example="30 deg")


@dataclass(frozen=True)
class JointPosture(Node):
    """A fixed joint posture: explicit ``q``, or a named SRDF state (``half_sitting``), or ``initial``."""

    KIND = "joint_posture"
    name: str = ""
    q: tuple[float, ...] = param("vec", "joint configuration", dim=u.ANGLE, default=())
    state: str | None = param("name", "SRDF group state, or 'initial' for the posture at start",
                              positional=True, default=None)


@dataclass(frozen=True)
class FrameTarget(Node):
    """A target for a frame, world frame. ``relative`` adds it to the frame's initial pose."""

    KIND = "frame_target"
    name: str = ""
    position: tuple[float, ...] = param("vec", "target position, world frame", dim=u.LENGTH, length=3,
                                        default=(0.0, 0.0, 0.0))
    rpy: tuple[float, ...] = param("vec", "target orientation as roll, pitch, yaw", dim=u.ANGLE, length=3,
                                   default=(0.0, 0.0, 0.0))
    relative: bool = param("bool", "target is an offset from the frame's pose at start", default=False)


REFERENCE_KINDS = (JointTrajectory, JointCycle, PlannedTrajectory, JointPosture, FrameTarget)

#: reference names every spec may use without declaring them
BUILTIN_REFERENCES = ("initial",)

# =========================================================================================
# tasks
# =========================================================================================


@dataclass(frozen=True)
class Task(Node):
    """Base of every task. ``name`` labels its rows; ``weight`` scales it inside its level."""

    name: str | None = None
    weight: float = param("quantity", "weight of this task inside its level", minimum=0.0, exclusive_minimum=True,
                          default=1.0)

    #: control modes the task is defined for
    MODES: ClassVar[tuple[str, ...]] = ("velocity", "torque")
    #: the task needs a floating base
    FLOATING_ONLY: ClassVar[bool] = False
    #: every task kind, in the order defined (a subclass with a KIND registers itself)
    REGISTRY: ClassVar[dict[str, type]] = {}

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if cls.__dict__.get("KIND"):
            Task.REGISTRY[cls.KIND] = cls

    @property
    def label(self) -> str:
        return self.name if self.name is not None else self.KIND

    def check(self, level: "Level", declared: dict[str, tuple], rep) -> None:
        """Rules of this kind beyond its parameters', reported to ``rep`` (a Reporter); ``declared``
        maps each declaration-referring field to the nodes it names. Nothing by default."""

    def check_control(self, control: "Control", rep) -> None:
        """Rules of this kind that depend on the spec's control block (its mode and period),
        reported to ``rep``. Nothing by default."""


@dataclass(frozen=True)
class JointLimits(Task):
    """Joint position limits. Velocity mode: K(q_min − q) ≤ q̇ ≤ K(q_max − q) (T1).
    Torque mode: acceleration bounds that stop the joint before its limit (Table 3.2); with
    ``braking``, also bounds that keep it able to stop there at that deceleration."""

    KIND = "joint_limits"
    gain: float | None = param("quantity", "convergence gain K (velocity mode)", dim=u.RATE, minimum=0.0,
                               exclusive_minimum=True, default=None, example="0.2 /s")
    margin: float = param("quantity", "keep this far from the limits", dim=u.ANGLE, minimum=0.0, default=0.0)
    braking: float | None = param("quantity", "torque mode: the deceleration the joint can always count on to "
                                  "stop at its limit (at most the acceleration limit); unset: the one-step bound only",
                                  dim=u.ANGULAR_ACCEL, minimum=0.0, exclusive_minimum=True, default=None,
                                  example="30 rad/s^2", modes=("torque",))
    joints: tuple[str, ...] = param("strings", "joint name patterns (default all)", default=("*",),
                                    refers="joint pattern")


@dataclass(frozen=True)
class VelocityLimits(Task):
    """|q̇| ≤ scale · v_max from the model (velocity mode) or the acceleration that keeps it (torque):
    v̇ ≤ (v_max − q̇) / horizon, so the velocity approaches its limit no faster than exponentially."""

    KIND = "velocity_limits"
    scale: float = param("quantity", "fraction of the model velocity limits", dim=u.FRACTION, minimum=0.0,
                         exclusive_minimum=True, default=1.0)
    max: float | None = param("quantity", "uniform limit replacing the model's", dim=u.ANGULAR_SPEED, minimum=0.0,
                              exclusive_minimum=True, default=None)
    horizon: float | None = param("quantity", "torque mode: the time over which the joint may close its gap to the "
                                  "limit (at least the control period; unset: one period)", dim=u.TIME, minimum=0.0,
                                  exclusive_minimum=True, default=None, example="50 ms", modes=("torque",))
    joints: tuple[str, ...] = param("strings", "joint name patterns (default all)", default=("*",),
                                    refers="joint pattern")

    def check_control(self, control, rep) -> None:
        if self.horizon is not None and control.dt is not None and self.horizon < control.dt * (1 - 1e-9):
            rep.error(self.loc_of("horizon"), f"horizon {self.horizon * 1e3:g} ms is shorter than the control period "
                      f"{control.dt * 1e3:g} ms: the velocity could pass its limit within one period",
                      expected=f"a horizon of at least {control.dt * 1e3:g} ms")


@dataclass(frozen=True)
class AccelerationLimits(Task):
    """|v̇_j| ≤ max for the actuated joints: in torque mode on the decision v̇; in velocity mode on
    the change of the joint velocity command from the last one sent, |q̇ − q̇_last| ≤ max · dt."""

    KIND = "acceleration_limits"
    MODES = ("torque", "velocity")
    max: float = param("quantity", "joint acceleration bound", dim=u.ANGULAR_ACCEL, minimum=0.0,
                       exclusive_minimum=True, example="10 rad/s^2")
    joints: tuple[str, ...] = param("strings", "joint name patterns (default all)", default=("*",),
                                    refers="joint pattern")


@dataclass(frozen=True)
class JerkLimits(Task):
    """The joint velocity command's second difference over the last two commands sent,
    |q̇ − 2 q̇₁ + q̇₂| ≤ max · dt² (velocity mode): what a robot that rejects discontinuous
    commands (acceleration or jerk beyond its limits) accepts."""

    KIND = "jerk_limits"
    MODES = ("velocity",)
    max: float = param("quantity", "joint jerk bound", dim=u.ANGULAR_JERK, minimum=0.0,
                       exclusive_minimum=True, example="5000 rad/s^3")
    joints: tuple[str, ...] = param("strings", "joint name patterns (default all)", default=("*",),
                                    refers="joint pattern")


@dataclass(frozen=True)
class TorqueRateLimits(Task):
    """|τ − τ_last| ≤ max · dt per actuated joint, τ_last the torque command sent last (torque mode):
    what a robot that rejects discontinuous torque commands accepts (a Franka: 1,000 Nm/s)."""

    KIND = "torque_rate_limits"
    MODES = ("torque",)
    max: float = param("quantity", "joint torque rate bound", dim=u.TORQUE_RATE, minimum=0.0,
                       exclusive_minimum=True, example="900 Nm/s")
    joints: tuple[str, ...] = param("strings", "joint name patterns (default all)", default=("*",),
                                    refers="joint pattern")


@dataclass(frozen=True)
class TorqueLimits(Task):
    """|τ| ≤ scale · τ_max from the model's effort limits (torque mode); with ``gravity excluded``
    the bound is on τ − g(q), with ``both`` on the two."""

    KIND = "torque_limits"
    MODES = ("torque",)
    scale: float = param("quantity", "fraction of the model effort limits", dim=u.FRACTION, minimum=0.0,
                         exclusive_minimum=True, default=1.0)
    gravity: str = param("choice", "what the bounded torque contains: included (the joint torque τ the "
                         "motors give), excluded (τ − g(q): the command of a robot that adds its own gravity "
                         "torques and checks what it receives, a Franka), or both", choices=("included", "excluded",
                                                                                             "both"),
                         default="included")


@dataclass(frozen=True)
class VelocityDamper(Task):
    """Per skin cell: n_iᵀ J_i q̇ ≤ K (d_i − d_min) (thesis eq. 2.10, n_i outward cell normal); with
    ``along rays``, the same bound along each direction the cell casts a ray along (its normal and its
    cone's rays: a cell's reading may come from any of them)."""

    KIND = "velocity_damper"
    MODES = ("velocity",)
    sensors: tuple[str, ...] = param("names", "sensor groups", positional=True, refers="sensor")
    d_min: float = param("quantity", "safety distance", dim=u.LENGTH, minimum=0.0, exclusive_minimum=True,
                         example="58 mm")
    gain: float = param("quantity", "damper gain K", dim=u.RATE, minimum=0.0, exclusive_minimum=True,
                        example="0.1 /s")
    obstacle_speed: float = param("quantity", "compensate the obstacles' own motion, estimated from successive "
                                  "readings, and assume an obstacle just seen approaches this fast (0: obstacles "
                                  "stand still, thesis eq. 2.10)", dim=u.SPEED, minimum=0.0, default=0.0,
                                  example="0.5 m/s")
    along: str = param("choice", "the directions a cell's rows bound its approach along: its normal (one row a "
                       "cell, thesis eq. 2.10), or every direction it casts a ray along (a row each: the normal "
                       "and the cone's rays, for cells whose reading may come from anywhere in their cone)",
                       choices=("normal", "rays"), default="normal")
    unseen_speed: float | None = param("quantity", "bound a cell's approach along its rows by this speed while it "
                                       "sees nothing (default: no bound, thesis eq. 2.10): what it may have coming "
                                       "that it cannot see yet, beyond its range or behind its lag",
                                       dim=u.SPEED, minimum=0.0, default=None, example="0.1 m/s")

    def check(self, level, declared, rep) -> None:
        sensors = list(declared.get("sensors", ()))
        if self.along == "rays" and sensors and all(s.rays == 1 or s.cone == 0 for s in sensors):
            rep.warn(self.loc_of("along"), "'along rays' gives the rows 'along normal' gives: the cells of "
                     f"{', '.join(repr(s.name) for s in sensors)} cast one ray each, along their normal",
                     hint="declare the cells' cone (rays, cone) or drop 'along rays'")
        for sensor in sensors:
            if self.d_min >= sensor.range:
                rep.error(self.loc_of("d_min"), f"d_min ({self.d_min * 1000:g} mm) must be smaller than the range "
                          f"of sensor '{sensor.name}' ({sensor.range * 1000:g} mm)")
            elif self.d_min + sensor.margin() >= sensor.range:
                rep.warn(self.loc_of("d_min"), f"d_min ({self.d_min * 1000:g} mm) and the "
                         f"{sensor.margin() * 1000:g} mm by which sensor '{sensor.name}' takes its returns "
                         f"nearer (its noise and lag) reach its range ({sensor.range * 1000:g} mm): every return "
                         f"reads inside d_min, and the damper backs the robot away from anything the sensor sees",
                         hint="a longer range, a smaller d_min, or fewer sigmas")


@dataclass(frozen=True)
class ProtectiveStop(Task):
    """Stop-and-wait: every joint velocity is 0 while any reading of the sensors is below ``distance``,
    and within the joint speed limits otherwise (the robot resumes as soon as the readings clear)."""

    KIND = "protective_stop"
    MODES = ("velocity",)
    sensors: tuple[str, ...] = param("names", "sensor groups", positional=True, refers="sensor")
    distance: float = param("quantity", "stop while something is nearer than this", dim=u.LENGTH, minimum=0.0,
                            exclusive_minimum=True, example="15 cm")
    joint_speed: float | None = param("quantity", "joint speed limit while clear (default: the model's)",
                                      dim=u.ANGULAR_SPEED, minimum=0.0, exclusive_minimum=True, default=None)

    def check(self, level, declared, rep) -> None:
        for sensor in declared.get("sensors", ()):
            if self.distance > sensor.range:
                rep.error(self.loc_of("distance"), f"distance ({self.distance * 1000:g} mm) is beyond the range of "
                          f"sensor '{sensor.name}' ({sensor.range * 1000:g} mm): nothing that far is ever seen")


@dataclass(frozen=True)
class SpeedSeparation(Task):
    """Speed and separation monitoring in the spirit of ISO/TS 15066: the joint speeds are scaled by
    s = clip(v_allowed / robot_speed, 0, 1), where v_allowed is the largest robot speed v_r for which the
    separation S (the smallest reading; the range when nothing is seen) is at least the protective
    separation distance S_p = v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + C + Z (human motion during the
    reaction and stopping times, robot motion during the reaction, its stopping distance at constant
    deceleration, intrusion distance, position uncertainties)."""

    KIND = "speed_separation"
    MODES = ("velocity",)
    sensors: tuple[str, ...] = param("names", "sensor groups", positional=True, refers="sensor")
    human_speed: float = param("quantity", "speed of the approaching person, v_h", dim=u.SPEED, minimum=0.0,
                               default=1.6, example="1.6 m/s")
    reaction: float = param("quantity", "robot reaction time T_r (sensing and control)", dim=u.TIME, minimum=0.0,
                            default=0.1, example="0.1 s")
    stopping: float = param("quantity", "robot stopping time T_s", dim=u.TIME, minimum=0.0, default=0.3,
                            example="0.3 s")
    intrusion: float = param("quantity", "intrusion distance C", dim=u.LENGTH, minimum=0.0, default=0.0)
    uncertainty: float = param("quantity", "position uncertainty of person and robot, Z_d + Z_r", dim=u.LENGTH,
                               minimum=0.0, default=0.0)
    robot_speed: float = param("quantity", "robot speed at full joint speed (the nominal v_r)", dim=u.SPEED,
                               minimum=0.0, exclusive_minimum=True, default=1.0, example="1 m/s")
    joint_speed: float | None = param("quantity", "joint speed limit at full speed (default: the model's)",
                                      dim=u.ANGULAR_SPEED, minimum=0.0, exclusive_minimum=True, default=None)


@dataclass(frozen=True)
class DistanceDamper(Task):
    """Keep a sphere on one link away from a sphere on another link (self-collision) or on a link
    fixed in the world such as ``world`` (a scene object): with d the distance between the
    spheres' surfaces and n the unit vector from the second centre to the first (world),
    −nᵀ(J_a − J_b) q̇ ≤ K (d − d_min) while d < ``influence`` (eq. 2.10 between two bodies)."""

    KIND = "distance_damper"
    MODES = ("velocity",)
    link: str = param("name", "link carrying the first sphere", positional=True, refers="link")
    other: str = param("name", "link carrying the second sphere (a link fixed in the world for a scene object)",
                       refers="link")
    at: tuple[float, ...] = param("vec", "centre of the first sphere in its link's frame", dim=u.LENGTH, length=3,
                                  default=(0.0, 0.0, 0.0))
    other_at: tuple[float, ...] = param("vec", "centre of the second sphere in its link's frame", dim=u.LENGTH,
                                        length=3, default=(0.0, 0.0, 0.0))
    radius: float = param("quantity", "radius of the first sphere", dim=u.LENGTH, minimum=0.0, default=0.0)
    other_radius: float = param("quantity", "radius of the second sphere", dim=u.LENGTH, minimum=0.0, default=0.0)
    d_min: float = param("quantity", "safety distance between the surfaces", dim=u.LENGTH, minimum=0.0,
                         exclusive_minimum=True, example="5 cm")
    influence: float | None = param("quantity", "rows are active below this distance (default: always)",
                                    dim=u.LENGTH, minimum=0.0, exclusive_minimum=True, default=None)
    gain: float = param("quantity", "damper gain K", dim=u.RATE, minimum=0.0, exclusive_minimum=True,
                        example="0.5 /s")

    def check(self, level, declared, rep) -> None:
        if self.link == self.other:
            rep.error(self.loc_of("other"), f"both spheres are on link '{self.link}': their distance never changes, "
                      "so the damper keeps nothing apart",
                      hint="put the second sphere on another link, or on a link fixed in the world for an object")
        if self.influence is not None and self.influence <= self.d_min:
            rep.error(self.loc_of("influence"), f"influence {self.influence * 100:g} cm is not beyond d_min "
                      f"{self.d_min * 100:g} cm: the rows act from influence down to d_min, so they would never act "
                      "before the distance is already too small", hint="give an influence larger than d_min")


@dataclass(frozen=True)
class GainedTask(Task):
    """Base of the tracking tasks: one error e driven to zero with a first-order gain in
    velocity mode (ė = −gain·e) or a PD law in torque mode (ë = −kp·e − kd·ė)."""

    gain: float | None = param("quantity", "gain (velocity mode)", dim=u.RATE, minimum=0.0, exclusive_minimum=True,
                               default=None, example="1 /s")
    kp: float | None = param("quantity", "stiffness (torque mode)", dim=u.STIFFNESS, minimum=0.0,
                             exclusive_minimum=True, default=None, example="10 /s^2")
    kd: float | None = param("quantity", "damping (torque mode; default 2·sqrt(kp))", dim=u.RATE, minimum=0.0,
                             default=None)


@dataclass(frozen=True)
class Posture(GainedTask):
    """Joint posture / trajectory tracking. Velocity: q̇ = q̇_ff − K (q − q_ref) (T3).
    Torque: v̇ = kp (q_ref − q) + kd (v_ref − v)."""

    KIND = "posture"
    reference: str = param("name", "joint reference (trajectory, posture or 'initial')", positional=True,
                           refers="reference", refers_kinds=("joint_trajectory", "cycle", "planned", "joint_posture"),
                           builtins=("initial",))
    feedforward: bool = param("bool", "add the reference velocity", default=False)
    joints: tuple[str, ...] = param("strings", "joint name patterns (default all)", default=("*",),
                                    refers="joint pattern")


@dataclass(frozen=True)
class FramePosition(GainedTask):
    """Drive a frame's origin to a target (world frame)."""

    KIND = "frame_position"
    frame: str = param("name", "frame to move", positional=True, refers="frame")
    target: str = param("name", "frame_target reference", refers="reference", refers_kinds=("frame_target",))
    axes: str = param("choice", "world axes to control", choices=("xyz", "xy", "xz", "yz", "x", "y", "z"),
                      default="xyz")


@dataclass(frozen=True)
class FrameOrientation(GainedTask):
    """Drive a frame's orientation to a target (world frame, log-map error)."""

    KIND = "frame_orientation"
    frame: str = param("name", "frame to orient", positional=True, refers="frame")
    target: str = param("name", "frame_target reference", refers="reference", refers_kinds=("frame_target",))


@dataclass(frozen=True)
class CenterOfMass(GainedTask):
    """Drive the centre of mass to a target position (world frame)."""

    KIND = "com"
    target: str = param("name", "frame_target reference, or 'initial'", positional=True, refers="reference",
                        refers_kinds=("frame_target",), builtins=("initial",))
    axes: str = param("choice", "world axes to control", choices=("xyz", "xy", "xz", "yz", "x", "y", "z"),
                      default="xyz")


@dataclass(frozen=True)
class CapturePoint(Task):
    """Capture point inside the support polygon one tick ahead (eq. 3.2); with ``robust``,
    for every inertial parameter in the named polytopes (eqs. 3.3–3.6)."""

    KIND = "capture_point"
    MODES = ("torque",)
    FLOATING_ONLY = True
    support: tuple[str, ...] = param("names", "contacts whose corner points span the support polygon",
                                     positional=True, refers="contact")
    robust: tuple[str, ...] = param("names", "uncertainty polytopes to be robust to", default=(),
                                    refers="uncertainty")
    margin: float = param("quantity", "shrink the polygon by this distance", dim=u.LENGTH, minimum=0.0,
                          default=0.0)
    horizon: float | None = param("quantity", "Δt of eq. 3.2 (default: control dt)", dim=u.TIME, minimum=0.0,
                                  exclusive_minimum=True, default=None)
    terms: str = param("choice", "what the robust or chance bound covers: the CoM position (eq. 3.6); also its "
                       "velocity, the CoM drift acceleration and ω; or also the CoM Jacobian acting on v̇",
                       choices=("position", "velocity", "all"), default="position")
    accel_step: float | None = param("quantity", "terms all: the most each component of v̇ may change from one tick "
                                     "to the next (default 30 rad/s^2; m/s^2 for a base's linear part); the rows keep "
                                     "the CoM Jacobian's worst error over that change", dim=u.ANGULAR_ACCEL,
                                     minimum=0.0, exclusive_minimum=True, default=None, example="30 rad/s^2")
    chance: tuple[str, ...] = param("names", "uncertainty polytopes whose parameters are random (independent per "
                                    "link, as law says, mean at the controller's model): the bound of "
                                    "the terms chosen by terms holds with probability ≥ 1 − risk per support edge",
                                    default=(), refers="uncertainty")
    risk: float | None = param("quantity", "allowed probability that the true capture point passes an edge's chance "
                               "rows", dim=u.FRACTION,
                               minimum=0.0, exclusive_minimum=True, maximum=0.5, default=None, example="1 %")
    law: str | None = param("choice", "what the chance rows assume of the random parameters (default uniform): "
                            "uniform in the polytope (a rigorous sub-Gaussian tail), any law inside it with the "
                            "model as mean (rigorous, wider: Hoeffding), or gaussian (the sum taken as normal with "
                            "its uniform-law variance: a model, no guarantee)",
                            choices=("uniform", "any", "gaussian"), default=None)

    def check(self, level, declared, rep) -> None:
        if self.terms != "position" and not (self.robust or self.chance):
            rep.error(self.loc_of("terms"), f"terms {self.terms} needs robust or chance: without uncertainty "
                      "polytopes there is nothing to be uncertain about",
                      hint="name the polytopes, e.g. 'robust [links]' or 'chance [links]', or drop terms")
        if self.accel_step is not None and self.terms != "all":
            rep.error(self.loc_of("accel_step"), "accel_step applies to terms all only",
                      hint="add 'terms all' or drop accel_step")
        if self.chance and self.robust:
            rep.error(self.loc_of("chance"), "chance and robust exclude each other: a row is either a worst case "
                      "or a probabilistic bound", hint="keep one of them")
        if self.chance and self.risk is None:
            rep.error(self.loc_of("chance"), "chance needs risk: the allowed probability of a violated row",
                      hint="add e.g. 'risk 1 %'")
        if self.risk is not None and not self.chance:
            rep.error(self.loc_of("risk"), "risk applies to chance rows only",
                      hint="name the polytopes with 'chance [links]', or drop risk")
        if self.law is not None and not self.chance:
            rep.error(self.loc_of("law"), "law applies to chance rows only",
                      hint="name the polytopes with 'chance [links]', or drop law")


@dataclass(frozen=True)
class FrictionCone(Task):
    """Contact forces inside the friction cone, linearised as a pyramid of ``faces`` faces.
    ``fit inscribed`` (the default) puts the pyramid's edges on the cone: every admitted force has
    ‖f_t‖ ≤ μ f_n, and along a face's middle it gives up cos(π/faces) of μ (29 % at 4 faces, 8 %
    at 8, 2 % at 16). ``fit circumscribed`` makes the faces tangent to the cone: it admits every
    force of the cone and, along its edges, tangential forces up to μ/cos(π/faces) (41 % beyond
    μ at 4 faces) that the contact cannot hold."""

    KIND = "friction_cone"
    MODES = ("torque",)
    FLOATING_ONLY = True
    contacts: tuple[str, ...] = param("names", "contacts", positional=True, refers="contact")
    model: str = param("choice", "how the cone is written: pyramid (linear rows; the exact second-order cone "
                       "is not offered)", choices=("pyramid",), default="pyramid",
                       rejected=(("cone", "an exact second-order cone needs a conic solver (Clarabel) for this "
                                  "level and every level below it — 2.0 ms per solve on the bundled humanoid "
                                  "against DAQP's 0.19 ms, more than its 2 ms control period",
                                  "write 'model pyramid' with more faces: 'faces 8' admits at most 8 % more "
                                  "tangential force than μ, 'faces 16' 2 %"),))
    faces: int = param("int", "faces of the pyramid", minimum=3, maximum=64, default=4)
    fit: str = param("choice", "the pyramid inside the cone (never admits a force the contact cannot hold) or "
                     "around it (admits every force the cone does, and some beyond it)",
                     choices=("inscribed", "circumscribed"), default="inscribed")

    def pyramid_mu(self, mu: float) -> float:
        """The friction coefficient of the pyramid's faces for a contact of friction ``mu``."""
        return mu * math.cos(math.pi / self.faces) if self.fit == "inscribed" else mu


@dataclass(frozen=True)
class ForceRegularization(Task):
    """Minimise tangential contact forces and contact moments (Righetti et al.)."""

    KIND = "force_regularization"
    MODES = ("torque",)
    FLOATING_ONLY = True
    contacts: tuple[str, ...] = param("names", "contacts", positional=True, refers="contact")


@dataclass(frozen=True)
class EquationsOfMotion(Task):
    """M v̇ + h = Sᵀτ + J_cᵀ f and rigid contacts J_c v̇ + J̇_c v = 0 (eq. 3.1); declare in a hard level."""

    KIND = "equations_of_motion"
    MODES = ("torque",)
    contacts: tuple[str, ...] = param("names", "active rigid contacts", positional=True, default=(),
                                      refers="contact")

    def check(self, level, declared, rep) -> None:
        if not level.hard:
            rep.error(self.loc, "equations_of_motion must be in a hard level",
                      hint="write 'level hard dynamics { equations_of_motion(...) }' or 'hard: true'")


@dataclass(frozen=True)
class Expression(GainedTask):
    """A user task over q, com, position(frame), rotation(frame). Velocity: ė = −K e (equality)
    or the damper form for inequalities; torque: ë = −kp e − kd ė."""

    KIND = "expr"
    constraint: object = param("constraint", "e.g. position(tool0)[2] >= 30 cm", positional=True)

    def check(self, level, declared, rep) -> None:
        from .expr import constant_value
        c = self.constraint
        if getattr(c, "op", None) == "in":
            lo, hi = constant_value(c.lo), constant_value(c.hi)
            if lo is not None and hi is not None and lo > hi:
                rep.error(c.lo.loc if c.lo.loc.line else self.loc_of("constraint"),
                          f"the interval's ends are reversed ({lo:g} > {hi:g}, SI units): no value lies in it",
                          hint="write [low, high]")


#: every task kind; a new kind is a Task subclass with a KIND defined in this module (it registers itself)
TASKS_BY_KIND = Task.REGISTRY
TASK_KINDS = tuple(TASKS_BY_KIND.values())


@dataclass(frozen=True)
class Level(Node):
    """One priority level. ``hard`` levels are never relaxed (their failure fails the tick)."""

    KIND = "level"
    name: str | None = None
    hard: bool = False
    tasks: tuple[Task, ...] = ()

    @property
    def label(self) -> str:
        if self.name is not None:
            return self.name
        return "+".join(t.label for t in self.tasks)


@dataclass(frozen=True)
class Spec(Node):
    """A whole controller spec."""

    KIND = "spec"
    robot: Robot = None  # type: ignore[assignment]
    control: Control = None  # type: ignore[assignment]
    sensors: tuple[SensorGroup, ...] = ()
    contacts: tuple[Sole | PointContact, ...] = ()
    uncertainties: tuple[Polytope, ...] = ()
    references: tuple[JointTrajectory | JointCycle | PlannedTrajectory | JointPosture | FrameTarget, ...] = ()
    levels: tuple[Level, ...] = ()

    # -- lookups -----------------------------------------------------------------------
    def sensor(self, name: str) -> SensorGroup:
        return _by_name(self.sensors, name, "sensor")

    def contact(self, name: str) -> Sole | PointContact:
        return _by_name(self.contacts, name, "contact")

    def uncertainty(self, name: str) -> Polytope:
        return _by_name(self.uncertainties, name, "uncertainty")

    def reference(self, name: str):
        return _by_name(self.references, name, "reference")

    def tasks(self):
        """Every (level index, task) pair in priority order."""
        for i, level in enumerate(self.levels):
            for t in level.tasks:
                yield i, t


def _by_name(items, name, what):
    for it in items:
        if it.name == name:
            return it
    raise KeyError(f"no {what} named {name!r}")


def target_poses(spec: "Spec") -> dict[str, set[str]]:
    """Per frame_target reference, the poses the tasks using it drive: a frame's name, or "the CoM"
    for a com task (a relative target is an offset from that pose at start)."""
    out: dict[str, set[str]] = {}
    for _, task in spec.tasks():
        target = getattr(task, "target", None)
        if not isinstance(target, str):
            continue
        pose = "the CoM" if isinstance(task, CenterOfMass) else getattr(task, "frame", None)
        if pose is not None:
            out.setdefault(target, set()).add(pose)
    return out


def relative_target_problems(spec: "Spec", relative: dict[str, bool]) -> list[tuple[str, str]]:
    """(target, message) for each relative target (``relative``: name -> is relative) whose tasks start
    from different poses: its offset would be taken from one of them and silently applied to all."""
    out = []
    for name, poses in target_poses(spec).items():
        if relative.get(name) and len(poses) > 1:
            out.append((name, f"relative target '{name}' is used by tasks that drive different poses "
                              f"({', '.join(sorted(poses))}): its offset starts from one pose at start"))
    return out
