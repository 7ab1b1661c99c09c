"""The skin's rays in a MuJoCo model: what each cell reads, blind to the robot itself by construction.

A cell sits on a link (a MuJoCo body of the same name) at ``position`` (link frame, m) and
casts ``rays`` rays along its directions (link frame) up to ``range`` (m). A reading is the
distance to the first geom a ray meets that is not the robot's: the rays skip the robot's geoms
by their geom group when no other geom shares the group (lexstack's own scenes put every robot
geom in group 3), and otherwise cast on past each robot geom they meet. Neither transparency
nor materials play a part (MuJoCo's rangefinder sensor only skips its own body and geoms
whose colour, or material's colour, has alpha 0).

Readings are per cell the smallest distance over its rays [m], −1 where no ray meets anything
within the range (as MuJoCo's rangefinder reports it).
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

#: a robot geom met by a ray is stepped past by this much before the ray goes on [m]
STEP_PAST = 1e-6
#: most robot geoms one ray is cast past (a ray through a robot that folds on itself)
MAX_PASSES = 8


@dataclass
class SkinGroup:
    """One sensor group's cells as arrays: the body each cell is on, its position (link frame,
    n × 3) and its rays' unit directions (link frame, n × r × 3; cells with fewer rays repeat
    their first), the number of rays per cell and the range per cell [m]."""

    bodies: np.ndarray
    positions: np.ndarray
    directions: np.ndarray
    rays: np.ndarray
    ranges: np.ndarray


class SkinRays:
    """Casts every skin group's rays in a compiled MuJoCo model (see the module docstring).

    ``cells`` maps a group name to its cells (objects with ``link``, ``position``, ``range``,
    ``ray_directions()``, as :class:`lexstack.compiler.skin.SkinCell`); ``robot_bodies`` are the
    ids of the robot's bodies, whose geoms the rays do not see."""

    def __init__(self, model: "mujoco.MjModel", cells: dict, robot_bodies):
        self.model = model
        robot = np.zeros(model.nbody, dtype=bool)
        robot[np.asarray(list(robot_bodies), dtype=int)] = True
        self._robot_geom = robot[model.geom_bodyid]
        groups_robot = set(model.geom_group[self._robot_geom].tolist())
        groups_other = set(model.geom_group[~self._robot_geom].tolist())
        #: geom groups 0-5 the rays see: all but those only robot geoms are in
        self.geomgroup = np.array([0 if (g in groups_robot and g not in groups_other) else 1 for g in range(6)],
                                  dtype=np.uint8)
        #: whether some robot geom shares a visible group (then rays cast on past robot geoms)
        self._recast = bool(self._robot_geom[np.isin(model.geom_group, np.flatnonzero(self.geomgroup))].any())
        self.groups: dict[str, SkinGroup] = {}
        for name, group_cells in cells.items():
            bodies, positions, directions, rays, ranges = [], [], [], [], []
            width = max((len(c.ray_directions()) for c in group_cells), default=1)
            for c in group_cells:
                bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, c.link)
                if bid < 0:
                    raise KeyError(f"skin group '{name}': link '{c.link}' is not a body of the MuJoCo model")
                dirs = np.asarray(c.ray_directions(), dtype=float).reshape(-1, 3)
                dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
                bodies.append(bid)
                positions.append(np.asarray(c.position, dtype=float))
                directions.append(np.vstack([dirs, np.repeat(dirs[:1], width - len(dirs), axis=0)]))
                rays.append(len(dirs))
                ranges.append(float(c.range))
            self.groups[name] = SkinGroup(np.array(bodies, dtype=int), np.array(positions).reshape(-1, 3),
                                          np.array(directions).reshape(-1, width, 3), np.array(rays, dtype=int),
                                          np.array(ranges))
        width = max((g.directions.shape[1] for g in self.groups.values()), default=1)
        self._geomid = np.zeros(width, dtype=np.int32)
        self._dist = np.zeros(width)
        #: per group, the last cast: ray origins (n × 3), directions (n × r × 3), distances (n × r, −1: none), world
        self.last: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def ray_count(self) -> int:
        return int(sum(g.rays.sum() for g in self.groups.values()))

    def read(self, data: "mujoco.MjData", group: str) -> np.ndarray:
        """Per cell of ``group`` the smallest ray distance [m], −1 where nothing is within range.
        Uses the body poses in ``data`` (after mj_forward / mj_step / mj_kinematics)."""
        g = self.groups[group]
        R = data.xmat[g.bodies].reshape(-1, 3, 3)
        origins = data.xpos[g.bodies] + np.einsum("nij,nj->ni", R, g.positions)
        directions = np.einsum("nij,nrj->nri", R, g.directions)
        distances = np.full(directions.shape[:2], -1.0)
        m, geomid, dist = self.model, self._geomid, self._dist
        for c in range(len(g.bodies)):
            k = int(g.rays[c])
            vec = np.ascontiguousarray(directions[c, :k]).ravel()
            mujoco.mj_multiRay(m, data, origins[c], vec, self.geomgroup, 1, -1, geomid[:k], dist[:k], None, k,
                               float(g.ranges[c]))
            distances[c, :k] = dist[:k]
            if self._recast:
                for r in np.flatnonzero((geomid[:k] >= 0) & self._robot_geom[np.maximum(geomid[:k], 0)]):
                    distances[c, r] = self._cast_past_robot(data, origins[c], directions[c, r], float(g.ranges[c]))
        distances[distances > g.ranges[:, None]] = -1.0
        self.last[group] = (origins, directions, distances)
        valid = np.where(distances >= 0, distances, np.inf)
        valid[np.arange(valid.shape[1])[None, :] >= g.rays[:, None]] = np.inf
        best = valid.min(axis=1)
        return np.where(np.isfinite(best), best, -1.0)

    def _cast_past_robot(self, data, origin: np.ndarray, direction: np.ndarray, cutoff: float) -> float:
        """One ray cast on past the robot geoms it meets: the distance to the first other geom
        within ``cutoff`` [m], −1 if none."""
        geomid = np.zeros(1, dtype=np.int32)
        travelled = 0.0
        for _ in range(MAX_PASSES):
            start = origin + travelled * direction
            hit = mujoco.mj_ray(self.model, data, start, direction, self.geomgroup, 1, -1, geomid)
            if hit < 0 or travelled + hit > cutoff:
                return -1.0
            if not self._robot_geom[geomid[0]]:
                return travelled + hit
            travelled += hit + STEP_PAST
        return -1.0
