"""Replanning out of local minima: the runtime side of a ``planned(...)`` reference.

A reactive stack (joint limits > velocity dampers > tracking) can stall in front of an
obstacle: the damper rows hold the arm back and the tracking has no other way to the
goal. A planned reference watches for that and asks a global planner for a way around.

* **Sensed obstacles.** Every tick, each skin cell reading a distance d below its range
  marks the points at distance d along each of the cell's rays (the reading is the
  nearest hit among the rays, and which ray saw it is not known, so every ray's point is
  marked), and the points behind it on each ray up to SHADOW_DEPTH (an obstacle seen from
  one side has some depth), world frame, merged on a 1 cm grid. Obstacles are assumed to
  stand still while they are remembered: for ever, or for ``memory`` seconds after a point
  was last seen.
* **Stall monitor.** The joint distance to the goal ‖q − q_goal‖ (Euclidean, rad) must
  shrink by ``progress`` within ``stall`` seconds whenever a damper row is active (tight
  at the solution); otherwise the tracking has stalled.
* **Looking ahead.** With ``ahead`` > 0 the reference does not wait for a stall: every
  LOOKAHEAD_PERIOD it checks the next ``ahead`` of the path it follows (path length, largest
  joint, from the reference point on; sampled every LOOKAHEAD_STEP) against the sensed points,
  and a configuration there nearer than ``clearance`` to one of them starts a query at once,
  while the skin first sees the obstacle rather than after the dampers have stopped the arm.
  The check only decides when to plan — the dampers keep the arm off the obstacle either way —
  so it may sample more coarsely than the planner. A query that finds no path holds the check
  off for ``stall`` seconds.
* **Planning.** On a stall (or a blocked path ahead), OMPL (``rrt_connect``, ``rrt`` or ``rrt_star``) searches joint
  space from the current configuration to the goal. A configuration is valid when every
  sensed point is at least ``clearance`` from the robot, the robot being one convex polytope
  per link: a 70-facet outer approximation (k-DOP) of the convex hull of the link's collision
  meshes (MuJoCo collides with those hulls). The distance test is conservative: the largest
  signed distance of the point to the polytope's facet planes, a lower bound of the
  Euclidean distance. A robot already nearer than the clearance (a damper holds it) may
  leave: within ESCAPE_RADIUS of the start the path keeps the distance it has, less
  ESCAPE_SLACK. Motions are checked every
  0.01 rad (largest joint); the path is shortcut and smoothed by OMPL's simplifier and
  then checked again, densely, before it is used. The search box is the joint limits cut
  to SEARCH_MARGINS beyond the start and the goal on each joint, the narrowest first: a tree
  grown in a box close to the straight way finds a short detour, where one grown in a wide
  box may wander off and give a long one. When the narrow box has no path within the
  ``budget`` (or its simplified path fails the dense check), the query searches the next box
  with a budget of its own.
* **Following.** The path becomes the reference: a point moving along it at ``speed``
  (fastest joint), which waits whenever the robot is more than ``lead`` (largest joint)
  behind it — the levels above the tracking stay in force, so a damper that holds the
  arm also holds the reference. A query that finds no path (the goal itself too close to
  a sensed point, or nothing within the ``budget``) keeps the current reference and is tried
  again after the next stall window; every query is counted and logged.

Planning runs beside the loop, in a :class:`~lexstack.runtime.plan_worker.PlanWorker`: the tick
that starts a query hands it a snapshot and goes on; the answer replaces the reference when the
planning clock says it has arrived and, checked again then, the path still keeps its clearance
from what the skin sensed meanwhile (:meth:`Replanner._still_clear`). The search's ``budget`` is
counted in state checks (STATES_PER_SECOND per second of budget), not in wall-clock time, and each
query seeds OMPL with the reference's ``seed`` plus the query's number, so a query's answer does not
depend on the machine's load. A ``cycle`` reference (:class:`CycleReference`) visits waypoints in a
loop with the same path follower, and replans each leg the same way when it is planned.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from lexstack.compiler.robots import RobotModel
from lexstack.compiler.skin import SkinCell, mesh_vertices
from lexstack.dsl.errors import LexstackError

from .plan_worker import (ABANDON_AFTER, STATES_PER_SECOND, PlanClock, PlanQuery, PlanWorker, PlanWorkerError,
                          QueryProgress)

log = logging.getLogger("lexstack.runtime")

#: grid on which sensed points are merged [m]
SENSED_VOXEL = 0.01
#: an obstacle seen along a ray is assumed to fill the ray this far behind the hit [m]
SHADOW_DEPTH = 0.05
#: a robot already closer than the clearance (held by a damper) may plan away from its start: within
#: ESCAPE_RADIUS of it (largest joint, rad) the path keeps the present distance less ESCAPE_SLACK [m]
ESCAPE_SLACK = 0.005
ESCAPE_RADIUS = 0.2
#: largest joint step between two configurations OMPL checks along a motion [rad]
MOTION_STEP = 0.01
#: largest joint step between two configurations OMPL checks while it searches [rad]; what it finds is
#: checked again every MOTION_STEP before it is used
SEARCH_STEP = 0.02
#: the search boxes a query tries in turn: this far beyond the start and the goal on each joint [rad]
SEARCH_MARGINS = (0.5, math.pi / 2)
#: the goal counts as reached within this joint distance [rad]
GOAL_TOLERANCE = 1e-3
#: how often a reference with ``ahead`` checks the path ahead against the sensed points [s]
LOOKAHEAD_PERIOD = 0.05
#: largest joint step between two configurations checked along the path ahead [rad]
LOOKAHEAD_STEP = 0.03
#: configurations the loop checks against the sensed points in one tick (the path ahead, a path at
#: switch time); a check of more goes on over the next ticks, so that no tick takes much longer
SCAN_SAMPLES_PER_TICK = 4
#: a damper row counts as active when its rate is within this of its bound [row units]
ACTIVE_TOL = 1e-6


class PlanningError(LexstackError, RuntimeError):
    """The planning library is missing or the robot has no geometry to plan with."""


# --------------------------------------------------------------------------------------------
# what the skin has seen
# --------------------------------------------------------------------------------------------
class SensedObstacles:
    """Points the skin has sensed, world frame [m], one per occupied cell of a ``voxel`` grid, each with
    the last time it was seen; points not seen for ``memory`` seconds are forgotten (inf: never)."""

    _OFFSET = 1 << 20            # voxel indices within ±2^20 (±10 km at 1 cm) pack into one int64 key

    def __init__(self, voxel: float = SENSED_VOXEL, memory: float = math.inf):
        self.voxel = voxel
        self.memory = memory
        self._keys = np.zeros(0, dtype=np.int64)      # sorted
        self._points = np.zeros((0, 3))
        self._seen = np.zeros(0)                      # when each point was last seen [s]
        self._first = np.zeros(0)                     # and first seen (since it was last forgotten) [s]

    def _key(self, P: np.ndarray) -> np.ndarray:
        ijk = np.floor(P / self.voxel).astype(np.int64) + self._OFFSET
        return (ijk[:, 0] << 42) | (ijk[:, 1] << 21) | ijk[:, 2]

    def add(self, points: np.ndarray, t: float = 0.0) -> int:
        """Add world points (k, 3) [m] seen at time t [s]; returns how many grid cells were new."""
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        if not len(P):
            return 0
        keys, first = np.unique(self._key(P), return_index=True)
        at = np.searchsorted(self._keys, keys)
        known = (at < len(self._keys)) & (self._keys[np.minimum(at, len(self._keys) - 1)] == keys) \
            if len(self._keys) else np.zeros(len(keys), bool)
        self._seen[at[known]] = t
        fresh = ~known
        if fresh.any():
            keys_all = np.concatenate([self._keys, keys[fresh]])
            order = np.argsort(keys_all, kind="stable")
            self._keys = keys_all[order]
            self._points = np.vstack([self._points, P[first[fresh]]])[order]
            self._seen = np.concatenate([self._seen, np.full(int(fresh.sum()), t)])[order]
            self._first = np.concatenate([self._first, np.full(int(fresh.sum()), t)])[order]
        return int(fresh.sum())

    def forget(self, t: float) -> int:
        """Drop the points last seen more than ``memory`` before t; returns how many."""
        if not math.isfinite(self.memory):
            return 0
        keep = t - self._seen <= self.memory
        dropped = int((~keep).sum())
        if dropped:
            self._keys, self._points = self._keys[keep], self._points[keep]
            self._seen, self._first = self._seen[keep], self._first[keep]
        return dropped

    @property
    def points(self) -> np.ndarray:
        """(N, 3) world points [m]."""
        return self._points

    def points_after(self, t: float) -> np.ndarray:
        """(k, 3) world points [m] first seen after t [s] (since they were last forgotten)."""
        return self._points[self._first > t]

    def __len__(self) -> int:
        return len(self._keys)


class SkinHits:
    """World points of skin readings: cell origin + d · ray direction, for every ray of a cell
    whose reading d is below its range."""

    def __init__(self, robot: RobotModel, cells: dict[str, list[SkinCell]]):
        self.model = robot.model
        self.data = robot.model.createData()
        self._groups = {}
        for group, cs in cells.items():
            frames = np.array([robot.frame_id(c.link) for c in cs], dtype=int)
            origins = np.array([c.position for c in cs], dtype=float).reshape(-1, 3)
            rays = [np.array(c.ray_directions(), dtype=float) for c in cs]
            ranges = np.array([c.range for c in cs], dtype=float)
            self._groups[group] = (frames, origins, rays, ranges)
        self._depths = np.arange(0.0, SHADOW_DEPTH + 1e-9, SENSED_VOXEL)

    def points(self, q: np.ndarray, distances: dict[str, np.ndarray]) -> np.ndarray:
        """(k, 3) world points [m] seen at configuration q (pinocchio order)."""
        out, updated = [], False
        for group, d in distances.items():
            if group not in self._groups:
                continue
            frames, origins, rays, ranges = self._groups[group]
            seen = np.nonzero(np.isfinite(d) & (d < ranges))[0]
            if not seen.size:
                continue
            if not updated:
                pin.framesForwardKinematics(self.model, self.data, q)
                updated = True
            for i in seen:
                M = self.data.oMf[int(frames[i])]
                # the hit at d on every ray, and the obstacle assumed behind it up to SHADOW_DEPTH
                local = origins[i] + (d[i] + self._depths)[:, None, None] * rays[i][None, :, :]
                out.append(local.reshape(-1, 3) @ M.rotation.T + M.translation)
        return np.vstack(out) if out else np.zeros((0, 3))


# --------------------------------------------------------------------------------------------
# the robot's geometry for planning
# --------------------------------------------------------------------------------------------
def shape_points(g, name: str = "") -> np.ndarray:
    """Points (k, 3) in the shape's frame whose convex hull contains the collision shape: a mesh's
    vertices, a box's corners, polyhedra circumscribing spheres, capsules and cylinders."""
    import coal

    if hasattr(g, "num_vertices") and g.num_vertices:
        return mesh_vertices(g)
    if isinstance(g, coal.Box):
        h = np.asarray(g.halfSide, dtype=float)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    # round shapes: rings of 16 points every 22.5° of latitude, pushed out by 1/cos²(π/16) so that
    # the polyhedron they span contains the round surface
    az = np.arange(16) * 2 * math.pi / 16
    grow = 1.0 / math.cos(math.pi / 16) ** 2
    if isinstance(g, (coal.Sphere, coal.Capsule)):
        r = float(g.radius) * grow
        h = float(getattr(g, "halfLength", 0.0))
        pts = []
        for e in np.linspace(-math.pi / 2, math.pi / 2, 9):
            # a capsule's upper half-sphere sits on +h, its lower one on −h; the equator ring is on both
            for centre in ((-h, h) if e == 0 and h else (math.copysign(h, e),)):
                pts += [[r * math.cos(e) * math.cos(a), r * math.cos(e) * math.sin(a), centre + r * math.sin(e)]
                        for a in az]
        return np.array(pts)
    if isinstance(g, coal.Cylinder):
        r, h = float(g.radius) / math.cos(math.pi / 16), float(g.halfLength)
        return np.array([[r * math.cos(a), r * math.sin(a), z] for z in (-h, h) for a in az])
    raise PlanningError(f"collision shape '{name}' ({type(g).__name__}) is not supported by the planner: meshes, "
                        f"boxes, spheres, capsules and cylinders are")


def bounding_directions(count: int = 64) -> np.ndarray:
    """Unit facet normals (count + 6, 3): a Fibonacci sphere plus the six axis directions."""
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    r = np.sqrt(1.0 - z * z)
    phi = k * math.pi * (3.0 - math.sqrt(5.0))
    fib = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    return np.vstack([fib, np.eye(3), -np.eye(3)])


@dataclass
class _Hull:
    joint: int                  # pinocchio joint the hull moves with
    name: str
    planes: np.ndarray          # (k, 4): unit outward normal (joint frame) and offset, n·x + b ≤ 0 inside
    centre: np.ndarray          # (3,) bounding sphere centre, joint frame [m]
    radius: float               # bounding sphere radius [m]
    box_low: np.ndarray         # (3,) the hull's bounding box, joint frame [m]: its axis-aligned facets
    box_high: np.ndarray


class LinkHulls:
    """One convex hull per moving body of the robot, in its joint's frame, from the collision meshes."""

    def __init__(self, robot: RobotModel):
        from scipy.spatial import ConvexHull

        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        geom = robot.collision_geometry()
        by_joint: dict[int, list[np.ndarray]] = {}
        names: dict[int, str] = {}
        for obj in geom.geometryObjects:
            if obj.parentJoint == 0:
                continue            # the fixed base cannot move into anything
            verts = shape_points(obj.geometry, obj.name)
            M = obj.placement
            by_joint.setdefault(obj.parentJoint, []).append(verts @ M.rotation.T + M.translation)
            names.setdefault(obj.parentJoint, self.model.names[obj.parentJoint])
        self.hulls: list[_Hull] = []
        directions = bounding_directions()
        for joint, parts in sorted(by_joint.items()):
            V = np.vstack(parts)
            P = V[ConvexHull(V).vertices]
            # an outer polytope of the hull with fixed facet normals (a k-DOP): it contains the hull, so
            # distances to it are lower bounds, at a fifth of the hull's facets
            planes = np.hstack([directions, -(P @ directions.T).max(axis=0)[:, None]])
            centre = 0.5 * (P.min(axis=0) + P.max(axis=0))
            self.hulls.append(_Hull(joint, names[joint], planes, centre,
                                    float(np.linalg.norm(P - centre, axis=1).max()), P.min(axis=0), P.max(axis=0)))
        self._centres = np.array([h.centre for h in self.hulls]).reshape(-1, 3)
        self._squared: tuple | None = None
        self._radii = np.array([h.radius for h in self.hulls])
        if not self.hulls:
            raise PlanningError(f"robot '{robot.name}' has no collision meshes on its moving links: nothing to "
                                f"plan with")

    def _placements(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rotations (h, 3, 3) and translations (h, 3) of the hulls' joint frames in the world at q."""
        pin.forwardKinematics(self.model, self.data, q)
        Ms = [self.data.oMi[h.joint] for h in self.hulls]
        return np.array([M.rotation for M in Ms]), np.array([M.translation for M in Ms])

    def distance_bound(self, q: np.ndarray, points: np.ndarray, cutoff: float = math.inf) -> float:
        """A lower bound of the distance from the robot at q to the nearest point (N, 3) [m]: per
        hull the largest signed distance to its facet planes (negative inside); ``cutoff`` when no
        point is within it of a hull's bounding sphere."""
        if not len(points):
            return cutoff
        R, T = self._placements(q)
        centres = np.einsum("hij,hj->hi", R, self._centres) + T                    # world
        reach = self._radii + min(cutoff, 1e3)
        if self._squared is None or self._squared[0] is not points:
            self._squared = (points, np.einsum("nk,nk->n", points, points))      # a query reuses one point set
        gap2 = self._squared[1][:, None] - 2.0 * (points @ centres.T) + np.einsum("hk,hk->h", centres, centres)
        near = gap2 < reach * reach                                                 # (N, h)
        best = cutoff
        for k in np.nonzero(near.any(axis=0))[0]:
            h = self.hulls[k]
            local = (points[near[:, k]] - T[k]) @ R[k]                              # world -> joint frame
            # the box planes are among the facets, so a point's box distance is at most its facet distance:
            # a point whose box distance is not below the best so far cannot lower it (the same result)
            box = np.maximum(local - h.box_high, h.box_low - local).max(axis=1)
            candidates = box < best
            if candidates.any():
                signed = (local[candidates] @ h.planes[:, :3].T + h.planes[:, 3]).max(axis=1)
                best = min(best, float(signed.min()))
        return best

    def clear(self, q: np.ndarray, points: np.ndarray, clearance: float) -> bool:
        """Every point is at least ``clearance`` from the robot at q (conservative)."""
        return self.distance_bound(q, points, cutoff=clearance) >= clearance


# --------------------------------------------------------------------------------------------
# OMPL
# --------------------------------------------------------------------------------------------
@dataclass
class PlanResult:
    path: np.ndarray | None     # (k, n) joint waypoints [rad], start first, goal last; None: no path
    reason: str                 # "ok", "start_blocked", "goal_blocked", "no_path", "path_invalid"
    wall_s: float
    states_checked: int = 0


class JointPlanner:
    """Joint-space planning with OMPL around sensed points (see the module docstring)."""

    def __init__(self, robot: RobotModel, hulls: LinkHulls, planner: str = "rrt_connect"):
        try:
            from ompl import base as ob, geometric as og, util as ou
        except ImportError as exc:           # pragma: no cover - ompl is a dependency
            raise PlanningError(f"a planned reference needs OMPL's Python bindings (pip install ompl): {exc}") from None
        self._ob, self._og, self._ou = ob, og, ou
        self.robot = robot
        self.hulls = hulls
        self.planner = planner
        self.lower = robot.model.lowerPositionLimit[robot.base_nq:].copy()
        self.upper = robot.model.upperPositionLimit[robot.base_nq:].copy()
        self._factories = {"rrt_connect": og.RRTConnect, "rrt": og.RRT, "rrt_star": og.RRTstar}

    def plan(self, start: np.ndarray, goal: np.ndarray, points: np.ndarray, clearance: float, budget: float,
             seed: int, progress: QueryProgress | None = None) -> PlanResult:
        """A path from ``start`` to ``goal`` (actuated joints [rad]) keeping ``clearance`` [m] from ``points``.
        ``progress`` (a worker's) is told every state check and may abandon the query: every check then
        fails and the result is ``abandoned``."""
        t0 = time.perf_counter()
        robot, hulls = self.robot, self.hulls
        checked = [0]
        progress = progress if progress is not None else QueryProgress.local()

        start = np.asarray(start, dtype=float)
        escape = [clearance]          # the clearance allowed near the start (see ESCAPE_RADIUS)

        def valid_q(joints) -> bool:
            checked[0] += 1
            progress.checks = checked[0]
            if progress.cancelled:
                return False
            joints = np.asarray(joints, dtype=float)
            near_start = escape[0] < clearance and np.abs(joints - start).max() <= ESCAPE_RADIUS
            return hulls.clear(robot.configuration(joints), points, escape[0] if near_start else clearance)

        if not valid_q(goal):
            return PlanResult(None, "goal_blocked", time.perf_counter() - t0, checked[0])
        if not valid_q(start):
            # the dampers hold the robot nearer than the clearance: near the start, the path keeps the
            # distance the robot has now (less ESCAPE_SLACK); everywhere else, the clearance
            # (the bound is conservative, so it may read below zero where the robot is a little off a
            # point: the path near the start then keeps at least that, never less)
            escape[0] = hulls.distance_bound(robot.configuration(start), points) - ESCAPE_SLACK
            if not valid_q(start):
                return PlanResult(None, "start_blocked", time.perf_counter() - t0, checked[0])
        reason, searched = "no_path", []
        for margin in SEARCH_MARGINS:
            if progress.cancelled:
                return PlanResult(None, "abandoned", time.perf_counter() - t0, checked[0])
            lo = np.maximum(self.lower, np.minimum(start, goal) - margin)
            hi = np.minimum(self.upper, np.maximum(start, goal) + margin)
            if any(np.array_equal(lo, a) and np.array_equal(hi, b) for a, b in searched):
                continue            # the joint limits cut it to a box already searched, with the same seed
            searched.append((lo, hi))
            waypoints = self._search(start, goal, lo, hi, valid_q, checked, budget, seed, progress)
            if waypoints is None:
                continue
            waypoints[0], waypoints[-1] = start, goal
            if self.path_clear(waypoints, valid_q):
                return PlanResult(waypoints, "ok", time.perf_counter() - t0, checked[0])
            reason = "path_invalid"
        return PlanResult(None, "abandoned" if progress.cancelled else reason, time.perf_counter() - t0, checked[0])

    def _search(self, start: np.ndarray, goal: np.ndarray, lo: np.ndarray, hi: np.ndarray, valid_q, checked: list,
                budget: float, seed: int, progress: QueryProgress) -> np.ndarray | None:
        """OMPL's simplified path (k, n) [rad] from start to goal inside the box [lo, hi] (n,) [rad], or None
        when the search finds none within ``budget`` (state checks, counted in ``checked[0]``)."""
        ob, og, ou = self._ob, self._og, self._ou
        n = len(start)
        level = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_NONE)          # reseeding after the first query logs an OMPL error
        try:
            ou.RNG.setSeed(int(seed) + 1)
            space = ob.RealVectorStateSpace(n)
            bounds = ob.RealVectorBounds(n)
            for i in range(n):
                bounds.setLow(i, float(lo[i]))
                bounds.setHigh(i, float(hi[i]))
            space.setBounds(bounds)
            setup = og.SimpleSetup(space)

            def valid_state(s) -> bool:
                return valid_q([s[i] for i in range(n)])

            setup.setStateValidityChecker(valid_state)
            info = setup.getSpaceInformation()
            # OMPL's resolution is a fraction of the space's extent (Euclidean); SEARCH_STEP in it
            # is at most SEARCH_STEP on the largest joint
            info.setStateValidityCheckingResolution(SEARCH_STEP / space.getMaximumExtent())
            a, b = space.allocState(), space.allocState()
            for i in range(n):
                a[i], b[i] = float(start[i]), float(goal[i])
            setup.setStartAndGoalStates(a, b)
            setup.setPlanner(self._factories[self.planner](info))
            # the budget is counted in state checks, not seconds, so a query's outcome does not depend
            # on how fast (or how loaded) the machine is
            limit = checked[0] + int(budget * STATES_PER_SECOND)
            solved = setup.solve(ob.PlannerTerminationCondition(lambda: checked[0] >= limit or progress.cancelled))
            if not (solved and setup.haveExactSolutionPath()):
                return None
            setup.simplifySolution()
            path = setup.getSolutionPath()
            waypoints = np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])
            setup.clear()
        finally:
            ou.setLogLevel(level)
        return waypoints

    @staticmethod
    def path_clear(waypoints: np.ndarray, valid) -> bool:
        """``valid`` holds at every configuration along the polyline, every MOTION_STEP (largest joint)."""
        for a, b in zip(waypoints[:-1], waypoints[1:]):
            steps = max(1, int(math.ceil(np.abs(b - a).max() / MOTION_STEP)))
            for s in np.linspace(0.0, 1.0, steps + 1):
                if not valid(a + s * (b - a)):
                    return False
        return True


def path_ahead(polyline: np.ndarray, length: float, step: float = LOOKAHEAD_STEP) -> np.ndarray:
    """Configurations (k, n) along a joint polyline (m, n) [rad] from its first point up to ``length``
    of path (largest joint per segment, summed) [rad], at most ``step`` apart on the largest joint;
    its first point alone when the polyline or ``length`` is empty."""
    P = np.asarray(polyline, dtype=float)
    out, left = [P[0]], float(length)
    for a, b in zip(P[:-1], P[1:]):
        if left <= 0.0:
            break
        span = float(np.abs(b - a).max())
        if span <= 0.0:
            continue
        reach = min(span, left)
        steps = max(1, int(math.ceil(reach / step)))
        out.extend(a + (b - a) * (reach / span) * (np.arange(1, steps + 1) / steps)[:, None])
        left -= reach
    return np.array(out)


# --------------------------------------------------------------------------------------------
# the reference
# --------------------------------------------------------------------------------------------
class PathFollower:
    """A point moving along a joint polyline at ``speed`` (largest joint, rad/s), held back when
    the robot trails it by more than ``lead`` (largest joint, rad)."""

    def __init__(self, waypoints: np.ndarray, speed: float, lead: float):
        self.waypoints = np.asarray(waypoints, dtype=float)
        seg = np.abs(np.diff(self.waypoints, axis=0)).max(axis=1)
        self._cum = np.concatenate([[0.0], np.cumsum(seg)])
        self.speed, self.lead = speed, lead
        self.s = 0.0
        self.moving = True          # False while the point waits for the robot: its velocity is then 0
        self._still = np.zeros(self.waypoints.shape[1])

    @property
    def length(self) -> float:
        return float(self._cum[-1])

    def _segment(self) -> tuple[int, float] | None:
        """(segment index, fraction along it) of the current position; None at the path's end."""
        c = self._cum
        if self.s >= c[-1]:
            return None
        k = int(np.searchsorted(c, self.s, side="right")) - 1
        span = c[k + 1] - c[k]
        return k, ((self.s - c[k]) / span if span > 0 else 0.0)

    def point(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_ref [rad], v_ref [rad/s]) at the current path position; v_ref is 0 while the point waits."""
        W, seg = self.waypoints, self._segment()
        if seg is None:
            return W[-1].copy(), self._still
        k, f = seg
        span = self._cum[k + 1] - self._cum[k]
        moving = self.moving and span > 0
        velocity = (W[k + 1] - W[k]) / span * self.speed if moving else self._still
        return W[k] + f * (W[k + 1] - W[k]), velocity

    def remaining(self) -> np.ndarray:
        """(k, n) the rest of the path: the current point, then the waypoints still ahead of it."""
        seg = self._segment()
        if seg is None:
            return self.waypoints[-1:].copy()
        return np.vstack([self.point()[0], self.waypoints[seg[0] + 1:]])

    def advance(self, q_joints: np.ndarray, dt: float) -> None:
        """Move the point on by speed·dt when the robot is within ``lead`` of it, else hold it still."""
        self.moving = bool(np.abs(q_joints - self.point()[0]).max() <= self.lead)
        if self.moving:
            self.s = min(self.s + self.speed * dt, self.length)


@dataclass
class PlanEvent:
    """One planning query (a stall, or a blocked path ahead) and what became of it.

    ``result`` is the planner's (:class:`PlanResult` reason); ``outcome`` what the reference did with
    it: ``applied`` (the path replaced the reference), ``no_path`` (the planner found none),
    ``dropped`` (a path that no longer kept its clearance from what the skin sensed while the query
    ran), ``stale`` (the leg it was planned for ended first) or ``abandoned`` (it outlived its
    budget). ``latency_s`` is the time from the query's tick to its answer in the controller's time
    (the clock's: see :mod:`lexstack.runtime.plan_worker`)."""

    time: float            # s, reference time of the tick that started the query
    reason: str            # PlanResult.reason
    wall_s: float          # the query's wall-clock time in its worker [s]
    sensed_points: int     # points in the query's snapshot
    waypoints: int
    states_checked: int
    trigger: str = "stall"  # "stall" or "ahead"
    outcome: str = "applied"
    latency_s: float = 0.0

    def as_dict(self) -> dict:
        return {"time_s": round(self.time, 6), "trigger": self.trigger, "result": self.reason,
                "outcome": self.outcome, "latency_s": round(self.latency_s, 6), "wall_s": round(self.wall_s, 4),
                "sensed_points": self.sensed_points, "waypoints": self.waypoints,
                "states_checked": self.states_checked}


@dataclass
class StallMonitor:
    """No decrease of the goal distance by ``progress`` [rad] for ``window`` [s] while a damper is active."""

    window: float
    progress: float
    _since: float | None = None
    _best: float = math.inf

    def restart(self, t: float, distance: float) -> None:
        self._since, self._best = t, distance

    def stalled(self, t: float, distance: float, damper_active: bool) -> bool:
        if self._since is None or not damper_active or distance < self._best - self.progress:
            self.restart(t, distance)
            return False
        return t - self._since >= self.window


@dataclass
class PlanSettings:
    """How a reference replans (the planned reference's parameters)."""

    planner: str = "rrt_connect"
    stall: float = 1.0
    progress: float = 0.01
    clearance: float = 0.03
    budget: float = 1.0
    seed: int = 1
    memory: float = math.inf
    ahead: float = 0.0          # rad of path checked ahead (0: replan on a stall only)


@dataclass(frozen=True)
class PlanningOptions:
    """Where a controller's planning queries run and when their answers count
    (:mod:`lexstack.runtime.plan_worker`): ``clock`` one of CLOCKS, ``worker`` one of WORKERS."""

    clock: str = "arrival"
    worker: str = "process"


@dataclass(frozen=True)
class JointPlannerFactory:
    """Builds a :class:`JointPlanner` for a robot inside a planning worker (pickles with the robot)."""

    robot: RobotModel
    planner: str = "rrt_connect"

    def __call__(self) -> JointPlanner:
        return JointPlanner(self.robot, LinkHulls(self.robot), self.planner)


@dataclass
class _Flight:
    query: PlanQuery
    trigger: str
    target: np.ndarray
    query_time: float       # reference time of the tick that started the query [s]


class Replanner:
    """What the skin saw, the stall monitor and the planning queries of one reference (module
    docstring). Queries run in a :class:`~lexstack.runtime.plan_worker.PlanWorker`, one at a time;
    the tick that starts one goes on with the current reference."""

    def __init__(self, name: str, robot: RobotModel, cells: dict, settings: PlanSettings,
                 options: PlanningOptions | None = None, factory=None):
        self.name, self.robot, self.settings = name, robot, settings
        self.options = options if options is not None else PlanningOptions()
        self.sensed = SensedObstacles(memory=settings.memory)
        self.hits = SkinHits(robot, cells)
        self.monitor = StallMonitor(settings.stall, settings.progress)
        self.events: list[PlanEvent] = []
        self.planning_s = 0.0
        self.in_flight_s = 0.0          # time a query was in flight [s]
        self.wait_s = 0.0               # of it, time the tracking was held back or stalled [s]
        self.worker = PlanWorker(factory if factory is not None else JointPlannerFactory(robot, settings.planner),
                                 self.options.worker)
        self.clock = PlanClock(self.options.clock)
        self._flight: _Flight | None = None
        self._queries = 0
        #: the robot's link hulls for the checks the loop itself makes (the path ahead, the switch): built
        #: now, not in the first tick that looks ahead (~30 ms on the UR5); the worker starts now too
        self.hulls = LinkHulls(robot)
        self.worker.start()
        self._next_look = -math.inf     # the next time a check of the path ahead starts
        self._look_after = -math.inf    # a failed query holds the check off until then
        self._look = None               # the check of the path ahead under way (a _scan generator)
        self._switch = None             # the switch-time check of an answer under way

    @property
    def busy(self) -> bool:
        """Whether a query is in flight."""
        return self._flight is not None

    @property
    def replans(self) -> int:
        return self.outcomes("applied")

    @property
    def plan_failures(self) -> int:
        return self.outcomes("no_path")

    def outcomes(self, outcome: str) -> int:
        """How many queries ended with ``outcome`` (see :class:`PlanEvent`)."""
        return sum(e.outcome == outcome for e in self.events)

    def close(self) -> None:
        """Stop the planning worker."""
        self.worker.close()

    def see(self, t: float, q: np.ndarray, distances: dict[str, np.ndarray]) -> None:
        seen = self.hits.points(q, distances)
        if len(seen):
            self.sensed.add(seen, t)

    def restart(self, t: float, joints: np.ndarray, target: np.ndarray) -> None:
        """A new target (or path): the stall window starts again, and a query for the old one is stale."""
        self.monitor.restart(t, float(np.linalg.norm(joints - target)))
        if self._flight is not None and not np.array_equal(self._flight.target, target):
            self.worker.abandon(wait=self.clock.mode != "arrival")
            self._record(self._flight, None, "stale", t)

    def settle(self, t: float) -> None:
        """Before the tick at t: with a simulated clock, wait (wall time) until it is known whether the
        query in flight has answered by t (see :class:`~lexstack.runtime.plan_worker.PlanClock`)."""
        if self._flight is not None:
            try:
                self.clock.settle(self.worker, t - self._flight.query_time)
            except PlanWorkerError as exc:
                self._worker_failed(t, exc)

    def _worker_failed(self, t: float, exc: PlanWorkerError) -> None:
        """The worker died or failed: the query is lost (``worker_failed``), the reference goes on as it
        was, and the worker is started again for the next query."""
        log.error("t=%.3f s: reference '%s': %s; the query is lost and the planning worker restarted", t,
                  self.name, exc)
        if self._flight is not None:
            self._record(self._flight, None, "worker_failed", t)
        self._look_after = t + self.settings.stall
        self.worker.close()
        self.worker.restarts += 1
        try:
            self.worker.start()
        except PlanWorkerError as again:
            log.error("reference '%s': the planning worker cannot be restarted (%s): it is tried again at the "
                      "next query", self.name, again)

    @property
    def _abandon_after(self) -> float:
        return ABANDON_AFTER * self.settings.budget * len(SEARCH_MARGINS)

    def blocked_ahead(self, t: float, path: np.ndarray) -> bool:
        """Whether a sensed point is within the clearance of the next ``ahead`` of ``path`` (k, n), the
        rest of the path the reference follows. A check starts every LOOKAHEAD_PERIOD, never while a
        failed query holds it off, and goes on over the next ticks, SCAN_SAMPLES_PER_TICK configurations
        a tick, on the path and the points it started with (module docstring); True at the tick it
        finds one."""
        cfg = self.settings
        if cfg.ahead <= 0.0 or t < self._look_after:
            self._look = None
            return False
        if self._look is None:
            if t < self._next_look:
                return False
            self._next_look = t + LOOKAHEAD_PERIOD
            self.sensed.forget(t)
            if not len(self.sensed.points):
                return False
            self._look = self._scan(path, path[0], self.sensed.points, cfg.ahead, escape=False)
        done, blocked = _advance(self._look, SCAN_SAMPLES_PER_TICK)
        if done:
            self._look = None
        return done and blocked is not None

    @property
    def scanning(self) -> bool:
        """Whether a check of the path ahead or of a path at switch time is under way."""
        return self._look is not None or self._switch is not None

    def replan(self, t: float, joints: np.ndarray, target: np.ndarray, damper_active: bool,
               path: np.ndarray | None = None, held: bool = False, dt: float = 0.0) -> np.ndarray | None:
        """After a tick at t: the path (k, n) to follow from ``joints`` to ``target`` when a query's answer
        has become available and still holds, else None. Starts a query when none is in flight and the
        tracking has stalled or the rest of the current ``path`` (k, n) is blocked ahead. ``held``: the
        reference point waits for the robot this tick (``dt`` long), for the time spent waiting."""
        if self._flight is not None:
            self.in_flight_s += dt
            if held or damper_active:
                self.wait_s += dt
            if self._switch is not None:
                return self._switch_step(t)
            try:
                return self._collect(t, joints, path)
            except PlanWorkerError as exc:
                self._worker_failed(t, exc)
                return None
        distance = float(np.linalg.norm(joints - target))
        if distance <= GOAL_TOLERANCE or not self.worker.free():
            return None             # at the goal, or the worker still stopping an abandoned query
        if path is not None and self.blocked_ahead(t, path):
            trigger = "ahead"
        elif self.monitor.stalled(t, distance, damper_active):
            trigger = "stall"
        else:
            return None
        cfg = self.settings
        self.sensed.forget(t)
        query = PlanQuery(self._queries, np.array(joints, dtype=float), np.array(target, dtype=float),
                          self.sensed.points.copy(), cfg.clearance, cfg.budget, cfg.seed + self._queries)
        self._queries += 1
        self._look = None
        self._flight = _Flight(query, trigger, np.array(target, dtype=float), t)
        try:
            self.worker.submit(query)
        except PlanWorkerError as exc:
            self._worker_failed(t, exc)
        self.monitor.restart(t, distance)
        return None

    def _collect(self, t: float, joints: np.ndarray, current: np.ndarray | None) -> np.ndarray | None:
        """The in-flight query's path once its answer is available at t and may replace the ``current``
        path (k, n; None when the reference does not look ahead) (see :meth:`_still_clear`)."""
        flight = self._flight
        elapsed = t - flight.query_time
        answer = self.worker.answer()
        if not self.clock.available(answer, self.worker, elapsed):    # not there yet in the controller's time
            if elapsed >= self._abandon_after:
                self.worker.abandon(wait=self.clock.mode != "arrival")
                self._record(flight, None, "abandoned", t)
                self._look_after = t + self.settings.stall
                log.warning("t=%.3f s: reference '%s': the query started at %.3f s outlived its budget: abandoned",
                            t, self.name, flight.query_time)
            return None
        latency = self.clock.latency(answer, self.worker, elapsed)
        self.worker.release()
        result = answer.result
        self.planning_s += answer.wall_s
        why = "stalled" if flight.trigger == "stall" else "is blocked ahead"
        if result.path is None:
            self._record(flight, answer, "no_path", t, latency)
            self._look_after = t + self.settings.stall
            log.warning("t=%.3f s: reference '%s' %s at %.3f s; no path (%s) around %d sensed points (latency "
                        "%.3f s): keeping the current reference", t, self.name, why, flight.query_time,
                        result.reason, len(flight.query.points), latency)
            return None
        spliced = self._splice(joints, result.path)
        self._switch = (self._still_clear(spliced, joints, flight.query_time, t, current), spliced, answer,
                        latency, joints)
        return self._switch_step(t)

    def _switch_step(self, t: float) -> np.ndarray | None:
        """Go on with the switch-time check of an answer's path (SCAN_SAMPLES_PER_TICK configurations a
        tick); the path once it has passed, None while under way or when it is dropped."""
        check, spliced, answer, latency, joints = self._switch
        done, clear = _advance(check, SCAN_SAMPLES_PER_TICK)
        if not done:
            return None
        self._switch = None
        flight = self._flight
        if not clear:
            self._record(flight, answer, "dropped", t, latency)
            self._look_after = t + LOOKAHEAD_PERIOD
            log.info("t=%.3f s: reference '%s': the path planned at %.3f s no longer keeps its clearance from "
                     "what the skin sensed since: dropped", t, self.name, flight.query_time)
            return None
        self._record(flight, answer, "applied", t, latency)
        log.info("t=%.3f s: reference '%s' %s at %.3f s; follows a path of %d waypoints around %d sensed points "
                 "(latency %.3f s)", t, self.name, "stalled" if flight.trigger == "stall" else "is blocked ahead",
                 flight.query_time, len(spliced), len(flight.query.points), latency)
        self.monitor.restart(t, float(np.linalg.norm(joints - flight.target)))
        return spliced

    def _record(self, flight: _Flight, answer, outcome: str, t: float, latency: float | None = None) -> None:
        result = answer.result if answer is not None else None
        self.events.append(PlanEvent(
            flight.query_time, result.reason if result is not None else outcome,
            answer.wall_s if answer is not None else 0.0, len(flight.query.points),
            0 if result is None or result.path is None else len(result.path),
            result.states_checked if result is not None else 0, flight.trigger, outcome,
            latency if latency is not None else t - flight.query_time))
        self._flight, self._switch = None, None

    @staticmethod
    def _splice(joints: np.ndarray, path: np.ndarray) -> np.ndarray:
        """The planned path (k, n) joined from where the robot is now: from ``joints`` straight to the
        nearest of the path's points (sampled every LOOKAHEAD_STEP, largest joint), then on along it."""
        best, where = math.inf, (0, 0.0)
        for k, (a, b) in enumerate(zip(path[:-1], path[1:])):
            steps = max(1, int(math.ceil(np.abs(b - a).max() / LOOKAHEAD_STEP)))
            for s in np.linspace(0.0, 1.0, steps + 1):
                gap = float(np.abs(a + s * (b - a) - joints).max())
                if gap < best:
                    best, where = gap, (k, s)
        k, s = where
        join = path[k] + s * (path[k + 1] - path[k]) if len(path) > 1 else path[0]
        out = [np.asarray(joints, dtype=float), join] + list(path[k + 1:])
        keep = [out[0]] + [p for prev, p in zip(out[:-1], out[1:]) if np.abs(p - prev).max() > 1e-12]
        return np.array(keep if len(keep) > 1 else [out[0], out[0]])

    def _still_clear(self, path: np.ndarray, joints: np.ndarray, since: float, now: float,
                     current: np.ndarray | None = None):
        """Whether the planned ``path`` (k, n), joined from ``joints``, may replace the reference at switch
        time: a generator that checks one configuration per step (driven by :func:`_advance`) and
        returns the answer. The path's first segment (the join from where the robot is now) must keep
        the clearance from every sensed point. Then: with ``ahead`` 0 the whole path must keep it from
        the points first sensed after ``since`` (the query planned around the others); with ``ahead``,
        the next ``ahead`` of it must, or else run further before it comes within the clearance of one
        of them than the ``current`` path (k, n) the reference follows does — the rest of both is
        checked as the robot goes, by the look ahead that started the query. Checked every
        LOOKAHEAD_STEP; near the robot's present configuration a path keeps the distance the robot
        has, less ESCAPE_SLACK, as the planner's paths do."""
        self.sensed.forget(now)
        if (yield from self._scan(path[:2], joints, self.sensed.points, math.inf)) is not None:
            return False
        points = self.sensed.points_after(since)
        horizon = self.settings.ahead if self.settings.ahead > 0.0 else math.inf
        blocked = yield from self._scan(path[1:], joints, points, horizon)
        if blocked is None:
            return True
        if current is None or not math.isfinite(horizon):
            return False
        blocked_now = yield from self._scan(current, joints, points, blocked)
        return blocked_now is not None and blocked_now < blocked

    def _scan(self, polyline: np.ndarray, joints: np.ndarray, points: np.ndarray, length: float,
              escape: bool = True):
        """How far along ``polyline`` (k, n) [rad, largest joint per segment] the first configuration
        nearer than the clearance to one of ``points`` lies, sampled every LOOKAHEAD_STEP up to ``length``
        (None when there is none): a generator that checks one configuration per step. With ``escape``,
        near ``joints`` the distance the robot has there, less ESCAPE_SLACK, is allowed."""
        cfg, hulls, robot = self.settings, self.hulls, self.robot
        if not len(points):
            return None
        near = cfg.clearance
        if escape:
            near = min(cfg.clearance, hulls.distance_bound(robot.configuration(joints), points, cfg.clearance)
                       - ESCAPE_SLACK)
            yield
        samples = path_ahead(polyline, length)
        along = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(samples, axis=0)).max(axis=1))])
        for q, s in zip(samples, along):
            allowed = near if np.abs(q - joints).max() <= ESCAPE_RADIUS else cfg.clearance
            if not hulls.clear(robot.configuration(q), points, allowed):
                return float(s)
            yield
        return None


def _advance(check, steps: int):
    """Drive a check generator (:meth:`Replanner._scan`, :meth:`Replanner._still_clear`) by up to ``steps``
    configurations: (True, its answer) once it has one, else (False, None)."""
    try:
        for _ in range(steps):
            next(check)
    except StopIteration as stop:
        return True, stop.value
    return False, None


@dataclass
class PlannedReference:
    """A joint reference that starts as straight waypoints and replans on a stall (module docstring).

    Called like a trajectory sequencer: ``ref(t) -> (q_ref, v_ref)``; :meth:`observe` after each
    solved tick feeds it the state, the readings and whether a damper row was active."""

    name: str
    initial: object                     # JointTrajectorySequencer: the straight waypoints
    goal_q: np.ndarray                  # (n,) actuated joints [rad]
    robot: RobotModel
    cells: dict
    dt: float
    settings: PlanSettings = field(default_factory=PlanSettings)
    speed: float = 0.3
    lead: float = 0.05
    options: PlanningOptions | None = None

    def __post_init__(self) -> None:
        self.replanner = Replanner(self.name, self.robot, self.cells, self.settings, self.options)
        self.follower: PathFollower | None = None

    # the sequencer interface
    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        if self.follower is not None:
            return self.follower.point()
        return self.initial(t)

    @property
    def goal(self) -> np.ndarray:
        return self.goal_q.copy()

    @property
    def end_time(self) -> float:
        return self.initial.end_time

    def _rest(self, t: float) -> np.ndarray | None:
        """The rest of the path from the reference point at t on (k, n), when the reference looks ahead."""
        if self.settings.ahead <= 0.0:
            return None
        if self.follower is not None:
            return self.follower.remaining()
        ahead = self.initial.points[self.initial.times > t]
        return np.vstack([self.initial(t)[0], ahead])

    def observe(self, t: float, q: np.ndarray, distances: dict[str, np.ndarray], damper_active: bool) -> None:
        """After a solved tick at reference time t [s]: remember what the skin saw, move the path point,
        start a query when the tracking has stalled or the path ahead is blocked, and follow a query's
        path once its answer is available."""
        self.replanner.see(t, q, distances)
        joints = self.robot.joint_positions(q)
        if self.follower is not None:
            self.follower.advance(joints, self.dt)
        held = self.follower is not None and not self.follower.moving
        path = self.replanner.replan(t, joints, self.goal_q, damper_active, self._rest(t), held, self.dt)
        if path is not None:
            self.follower = PathFollower(path, self.speed, self.lead)


@dataclass
class CycleReference:
    """Waypoints visited in a loop, for ever: a point moves from each waypoint to the next at ``speed``
    and waits whenever the robot trails it by more than ``lead``; the next leg starts once the robot is
    within ``tolerance`` (largest joint) of the waypoint. Each return to the first waypoint completes a
    cycle. With ``settings`` it also replans a leg on a stall, as a planned reference does (a query
    still in flight when its leg ends is stale).

    ``held_s``: the time the point spent waiting for the robot (stopped, slowed or held back)."""

    name: str
    waypoints: np.ndarray               # (m, n) actuated joints [rad], m ≥ 2
    robot: RobotModel
    cells: dict
    dt: float
    speed: float = 0.3
    lead: float = 0.05
    tolerance: float = 0.01
    settings: PlanSettings | None = None
    options: PlanningOptions | None = None

    def __post_init__(self) -> None:
        self.leg = 0                    # heading for waypoint leg + 1
        self.cycles = 0
        self.held_s = 0.0
        self.replanner = (Replanner(self.name, self.robot, self.cells, self.settings, self.options)
                          if self.settings is not None else None)
        self.follower = PathFollower(self.waypoints[:2], self.speed, self.lead)

    @property
    def target(self) -> np.ndarray:
        return self.waypoints[(self.leg + 1) % len(self.waypoints)]

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return self.follower.point()

    @property
    def goal(self) -> None:
        return None                     # no final pose: the loop goes on

    @property
    def end_time(self) -> float:
        return math.inf

    def observe(self, t: float, q: np.ndarray, distances: dict[str, np.ndarray], damper_active: bool) -> None:
        joints = self.robot.joint_positions(q)
        if self.replanner is not None:
            self.replanner.see(t, q, distances)
        self.follower.advance(joints, self.dt)
        if not self.follower.moving:
            self.held_s += self.dt
        arrived = self.follower.s >= self.follower.length and np.abs(joints - self.target).max() <= self.tolerance
        if arrived:
            self.leg = (self.leg + 1) % len(self.waypoints)
            if self.leg == 0:
                self.cycles += 1
            self.follower = PathFollower(np.array([joints, self.target]), self.speed, self.lead)
            if self.replanner is not None:
                self.replanner.restart(t, joints, self.target)
            return
        if self.replanner is not None:
            rest = self.follower.remaining() if self.settings.ahead > 0.0 else None
            path = self.replanner.replan(t, joints, self.target, damper_active, rest, not self.follower.moving,
                                         self.dt)
            if path is not None:
                self.follower = PathFollower(path, self.speed, self.lead)


def damper_rows(levels) -> list[tuple[int, int, int]]:
    """(level index, first row, end row) of every damper task (a family that declares DAMPER)."""
    return [(li, task.start, task.stop) for li, info in enumerate(levels) for task in info.tasks
            if task.damper and task.stop > task.start]


def damper_active(blocks: list[tuple[int, int, int]], rows, x: np.ndarray) -> bool:
    """Whether any damper row of ``blocks`` (see :func:`damper_rows`) is tight at the solution x."""
    for li, start, stop in blocks:
        r = rows[li]
        ub = r.ub[start:stop]
        finite = ub < 1e20
        if finite.any():
            ax = r.A[start:stop][finite] @ x
            if np.any(ax >= ub[finite] - ACTIVE_TOL * (1.0 + np.abs(ub[finite]))):
                return True
    return False
