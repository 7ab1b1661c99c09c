"""What a compiled stack hands the runtime besides its rows: typed records of its references and
contacts.

The runtime asks a record what it is by its type (``isinstance``), never by a kind string; the
strings appear only in the saved stack's JSON (:func:`record_to_json`, :func:`reference_from_json`),
where they name the record type to rebuild.

* references: :class:`TrajectoryRecord` (joint waypoints), :class:`CycleRecord` (waypoints in a
  loop), :class:`PlannedRecord` (a trajectory that replans), :class:`PostureRecord` (a fixed joint
  posture), :class:`TargetRecord` (a frame's target pose);
* :class:`ContactRecord` — one contact: its frame, sole corners, friction and where its force
  variables sit in the decision vector.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields


@dataclass(frozen=True)
class WaypointRecord:
    """A joint configuration ``q`` [rad] (actuated joints, model order; empty: only ``joints``)
    reached ``duration`` [s] after the previous one, or some ``joints`` by (name, value [rad])."""

    q: tuple[float, ...]
    joints: tuple[tuple[str, float], ...]
    duration: float


@dataclass(frozen=True, kw_only=True)
class TrajectoryRecord:
    """A joint-space reference through ``waypoints`` joined by straight lines."""

    KIND = "joint_trajectory"
    waypoints: tuple[WaypointRecord, ...]

    @property
    def cycling(self) -> bool:
        """Whether it visits its waypoints in a loop."""
        return False


@dataclass(frozen=True, kw_only=True)
class CycleRecord(TrajectoryRecord):
    """Waypoints visited in a loop at ``speed`` [rad/s], the reference at most ``lead`` [rad] ahead
    of the robot, a waypoint reached within ``tolerance`` [rad]."""

    KIND = "cycle"
    speed: float
    lead: float
    tolerance: float

    @property
    def cycling(self) -> bool:
        return True


@dataclass(frozen=True, kw_only=True)
class PlannedRecord(CycleRecord):
    """A trajectory that replans toward ``goal`` [rad] (empty: the last waypoint) when it stalls at a
    damper; the planner's settings as the spec gives them (``memory`` None: never forget). Every
    field comes from the spec node: the record holds no defaults of its own."""

    KIND = "planned"
    goal: tuple[float, ...]
    planner: str
    stall: float
    progress: float
    clearance: float
    budget: float
    seed: int
    cycle: bool
    memory: float | None
    ahead: float

    @property
    def cycling(self) -> bool:
        return self.cycle

    @property
    def memory_s(self) -> float:
        """How long a sensed point is remembered [s] (inf: for ever)."""
        return math.inf if self.memory is None else float(self.memory)


@dataclass(frozen=True)
class PostureRecord:
    """A fixed joint posture: ``q`` [rad], or a named SRDF ``state`` ("initial": the posture at start)."""

    KIND = "joint_posture"
    q: tuple[float, ...]
    state: str | None


@dataclass(frozen=True)
class TargetRecord:
    """A frame's target: ``position`` [m] and ``rpy`` [rad], world frame, or offsets from the frame's
    pose at start when ``relative``."""

    KIND = "frame_target"
    position: tuple[float, ...]
    rpy: tuple[float, ...]
    relative: bool


REFERENCE_RECORDS = {cls.KIND: cls for cls in (TrajectoryRecord, CycleRecord, PlannedRecord, PostureRecord,
                                               TargetRecord)}


@dataclass(frozen=True)
class ContactRecord:
    """One contact as the compiled rows hold it: on ``frame``, its sole ``corners`` (frame
    coordinates [m], one per row; a point contact: its one point), friction ``mu``, its force
    variables x[force_start:force_start + size] (a 6-D wrench when ``wrench``, else 3-D forces per
    corner), whether it is a ``point`` contact with its world ``normal``, and the foot ball's
    ``radius`` [m] the simulation gives a point contact (None: a flat sole)."""

    frame: str
    corners: tuple[tuple[float, float, float], ...]
    mu: float
    force_start: int
    wrench: bool
    size: int
    point: bool = False
    normal: tuple[float, float, float] | None = None
    radius: float | None = None


def record_to_json(record) -> dict:
    """A reference or contact record as JSON (a reference with its kind)."""
    out = asdict(record)
    kind = getattr(type(record), "KIND", None)
    return out if kind is None else {"kind": kind, **out}


def reference_from_json(data: dict):
    """The reference record a saved stack's JSON describes."""
    cls = REFERENCE_RECORDS[data["kind"]]
    values = {f.name: data[f.name] for f in fields(cls) if f.name in data}
    if "waypoints" in values:
        values["waypoints"] = tuple(WaypointRecord(tuple(w["q"]), tuple(tuple(j) for j in w["joints"]), w["duration"])
                                    for w in values["waypoints"])
    for name in ("q", "goal", "position", "rpy"):
        if name in values:
            values[name] = tuple(values[name])
    return cls(**values)


def contact_from_json(data: dict) -> ContactRecord:
    """The contact record a saved stack's JSON describes."""
    values = dict(data)
    values["corners"] = tuple(tuple(c) for c in values["corners"])
    if values.get("normal") is not None:
        values["normal"] = tuple(values["normal"])
    return ContactRecord(**values)
