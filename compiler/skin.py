"""Skin cells: expand sensor declarations into cells with a position and an outward normal.

Every cell is attached to a link and expressed in that link's frame (the
pinocchio/URDF body frame): ``position`` in m, ``normal`` a unit vector.
``link_cover`` samples the link's collision meshes, so it needs the geometry
that pinocchio loads from the URDF.
"""
from __future__ import annotations

import dataclasses

import math
from dataclasses import dataclass

import numpy as np

from lexstack.dsl import spec as S
from lexstack.dsl.errors import LexstackError

from .robots import RobotModel


@dataclass(frozen=True)
class SkinCell:
    """One proximity cell: ``link`` frame, ``position`` [m] and unit ``normal`` in that frame."""

    group: str
    index: int
    link: str
    position: tuple[float, float, float]
    normal: tuple[float, float, float]
    range: float
    rays: int
    cone: float
    #: the group's lost-return hold [s] (0: none) and the obstacle speed bound it assumes [m/s]
    hold: float = 0.0
    approach: float = 0.5
    #: how much nearer every return is taken before the rows read it [m]: the group's declared
    #: noise (sigmas · σ) and lag (approach · lag), 0 for exact readings
    margin: float = 0.0
    #: how much two successive readings may differ by the declared noise alone [m] (sigmas · σ · √2)
    noise_band: float = 0.0
    #: the group's rule for a lost return: "cautious" or "plausible" (runtime/skin_hold.py)
    release: str = "cautious"

    def ray_directions(self) -> list[tuple[float, float, float]]:
        """Unit ray directions in the link frame: the normal, then rays on the IR cone."""
        n = np.asarray(self.normal)
        dirs = [tuple(n)]
        if self.rays > 1 and self.cone > 0:
            a = np.cross(n, [1.0, 0, 0])
            if np.linalg.norm(a) < 1e-6:
                a = np.cross(n, [0, 1.0, 0])
            a /= np.linalg.norm(a)
            b = np.cross(n, a)
            for k in range(self.rays - 1):
                phi = 2 * math.pi * k / (self.rays - 1)
                d = math.cos(self.cone) * n + math.sin(self.cone) * (math.cos(phi) * a + math.sin(phi) * b)
                dirs.append(tuple(d / np.linalg.norm(d)))
        return dirs


class SkinError(LexstackError, ValueError):
    """A sensor declaration cannot be turned into cells (e.g. a link without collision mesh)."""


def _axis(name: str) -> np.ndarray:
    return {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}[name]


def ring_cells(s: S.ProximityRing) -> list[SkinCell]:
    a = _axis(s.axis)
    u = _axis({"x": "y", "y": "z", "z": "x"}[s.axis])
    w = np.cross(a, u)
    cells = []
    for i in range(s.cells):
        th = s.phase + 2 * math.pi * i / s.cells
        n = math.cos(th) * u + math.sin(th) * w
        p = s.at * a + s.radius * n
        cells.append(SkinCell(s.name, i, s.link, tuple(map(float, p)), tuple(map(float, n)), s.range, s.rays, s.cone))
    return cells


def list_cells(s: S.CellList) -> list[SkinCell]:
    out = []
    for i, c in enumerate(s.cells):
        n = np.asarray(c.normal, dtype=float)
        n = n / np.linalg.norm(n)
        out.append(SkinCell(s.name, i, c.link, tuple(map(float, c.position)), tuple(map(float, n)), s.range, s.rays,
                            s.cone))
    return out


def link_surfaces(robot: RobotModel, links: tuple[str, ...]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Collision-mesh triangles of each link, in the link frame: (vertices (k,3), faces (t,3))."""
    geom = robot.collision_geometry()
    model = robot.model
    out: dict[str, tuple[list, list]] = {link: ([], []) for link in links}
    for name in links:
        fid = robot.frame_id(name)
        frame = model.frames[fid]
        jMf = frame.placement
        for obj in geom.geometryObjects:
            if obj.parentJoint != frame.parentJoint:
                continue
            # a geometry belongs to a link when its parent frame is that link (or attached to it)
            if obj.parentFrame != fid and model.frames[obj.parentFrame].name != name:
                continue
            g = obj.geometry
            if hasattr(g, "num_tris") and g.num_tris > 0:
                verts, tris = mesh_vertices(g), _triangles(g)
            else:
                primitive = primitive_surface(g)
                if primitive is None:
                    continue
                verts, tris = primitive
            fMg = jMf.inverse() * obj.placement
            vl = (fMg.rotation @ verts.T).T + fMg.translation
            vs, fs = out[name]
            fs.append(tris + sum(len(v) for v in vs))
            vs.append(vl)
    result = {}
    for name, (vs, fs) in out.items():
        if not vs:
            raise SkinError(f"link '{name}' has no collision geometry to cover with cells (a mesh, box, "
                            f"sphere, cylinder or capsule)")
        result[name] = (np.vstack(vs), np.vstack(fs))
    return result


#: points around a primitive's circle when it is tessellated for link_cover
PRIMITIVE_SEGMENTS = 24


def primitive_surface(g) -> tuple[np.ndarray, np.ndarray] | None:
    """A collision primitive's surface as triangles in its own frame: (vertices (k, 3) [m], faces
    (t, 3), counter-clockwise seen from outside), or None for a shape that is not a box, sphere,
    cylinder or capsule (z is the axis of cylinders and capsules, as in coal and URDF)."""
    from scipy.spatial import ConvexHull
    kind = type(g).__name__
    n = PRIMITIVE_SEGMENTS
    ring = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    circle = np.column_stack([np.cos(ring), np.sin(ring), np.zeros(n)])
    if kind == "Box":
        h = np.asarray(g.halfSide, dtype=float)
        pts = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
    elif kind == "Cylinder":
        r, h = float(g.radius), float(g.halfLength)
        pts = np.vstack([r * circle + [0, 0, -h], r * circle + [0, 0, h]])
    elif kind in ("Sphere", "Capsule"):
        r = float(g.radius)
        h = float(g.halfLength) if kind == "Capsule" else 0.0
        lat = np.linspace(-math.pi / 2, math.pi / 2, n // 2 + 1)[1:-1]
        sphere = np.vstack([[0, 0, -1], [0, 0, 1]] + [math.cos(phi) * circle + [0, 0, math.sin(phi)] for phi in lat])
        up, down = sphere[sphere[:, 2] >= 0], sphere[sphere[:, 2] <= 0]
        pts = np.vstack([r * up + [0, 0, h], r * down - [0, 0, h]]) if h > 0 else r * sphere
    else:
        return None
    hull = ConvexHull(pts)
    faces = hull.simplices.copy()
    a, b, c = pts[faces[:, 0]], pts[faces[:, 1]], pts[faces[:, 2]]
    inward = np.einsum("ij,ij->i", np.cross(b - a, c - a), a - pts.mean(axis=0)) < 0
    faces[inward] = faces[inward][:, [0, 2, 1]]
    return pts, faces


def mesh_vertices(g) -> np.ndarray:
    """A coal mesh's vertices (k, 3) in its own frame [m]."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return np.array([np.asarray(g.vertices(i)) for i in range(g.num_vertices)], dtype=float)


def _triangles(g) -> np.ndarray:
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        out = []
        for i in range(g.num_tris):
            t = g.tri_indices(i)
            out.append([t[0], t[1], t[2]])
        return np.array(out, dtype=int)


def _apportion(total: int, weights: np.ndarray) -> np.ndarray:
    """Integer shares of ``total`` in proportion to ``weights``, each ≥ 1, summing to ``total``.

    Largest remainder: floor of every exact share, then one more to the largest
    fractional parts. Needs ``total ≥ len(weights)``.
    """
    n = len(weights)
    spare = total - n                          # one cell per link first, the rest by area
    exact = spare * weights / weights.sum()
    share = np.floor(exact).astype(int)
    left = spare - int(share.sum())
    share[np.argsort(-(exact - share), kind="stable")[:left]] += 1
    return share + 1


def cover_cells(s: S.LinkCover, robot: RobotModel) -> list[SkinCell]:
    """``s.cells`` cells spread evenly (farthest-point sampling) over the links' surfaces.

    Each link gets a share in proportion to its surface area, at least one cell.
    """
    surfaces = link_surfaces(robot, s.links)
    rng = np.random.default_rng(s.seed)
    # dense area-weighted samples on every link, then farthest-point subsampling to the cell count
    samples_p, samples_n, samples_link, link_area = [], [], [], []
    for li, name in enumerate(s.links):
        V, F = surfaces[name]
        a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
        cross = np.cross(b - a, c - a)
        area = 0.5 * np.linalg.norm(cross, axis=1)
        keep = area > 1e-12
        a, b, c, cross, area = a[keep], b[keep], c[keep], cross[keep], area[keep]
        normals = cross / (2 * area[:, None])
        link_area.append(area.sum())
        k = max(40 * s.cells // len(s.links), 200)
        idx = rng.choice(len(area), size=k, p=area / area.sum())
        r1, r2 = rng.random(k), rng.random(k)
        flip = r1 + r2 > 1
        r1[flip], r2[flip] = 1 - r1[flip], 1 - r2[flip]
        pts = a[idx] + r1[:, None] * (b[idx] - a[idx]) + r2[:, None] * (c[idx] - a[idx])
        samples_p.append(pts)
        samples_n.append(normals[idx])
        samples_link.append(np.full(k, li))
    P = np.vstack(samples_p)
    N = np.vstack(samples_n)
    L = np.concatenate(samples_link)
    # cells per link in proportion to its area, then farthest-point sampling within each link
    quota = _apportion(s.cells, np.array(link_area))
    cells: list[SkinCell] = []
    for li, name in enumerate(s.links):
        mask = L == li
        Pl, Nl = P[mask], N[mask]
        chosen = [int(rng.integers(len(Pl)))]
        dist = np.linalg.norm(Pl - Pl[chosen[0]], axis=1)
        for _ in range(min(quota[li], len(Pl)) - 1):
            j = int(np.argmax(dist))
            chosen.append(j)
            dist = np.minimum(dist, np.linalg.norm(Pl - Pl[j], axis=1))
        for j in chosen:
            n = Nl[j] / np.linalg.norm(Nl[j])
            p = Pl[j] + s.offset * n
            cells.append(SkinCell(s.name, len(cells), name, tuple(map(float, p)), tuple(map(float, n)), s.range,
                                  s.rays, s.cone))
    return cells


def expand_sensors(spec: S.Spec, robot: RobotModel) -> dict[str, list[SkinCell]]:
    """Every sensor group of the spec as its list of cells, in declaration order."""
    out = {}
    for s in spec.sensors:
        if isinstance(s, S.ProximityRing):
            out[s.name] = ring_cells(s)
        elif isinstance(s, S.CellList):
            out[s.name] = list_cells(s)
        elif isinstance(s, S.LinkCover):
            out[s.name] = cover_cells(s, robot)
        else:  # pragma: no cover - the schema admits no other kinds
            raise SkinError(f"unknown sensor kind {type(s).__name__}")
        out[s.name] = [dataclasses.replace(c, hold=s.hold, approach=s.approach, margin=s.margin(),
                                           noise_band=s.sigmas * s.noise * math.sqrt(2.0), release=s.release)
                       for c in out[s.name]]
    return out
