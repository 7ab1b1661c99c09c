"""Fill the compiled function's parameters for one tick (numeric, pinocchio).

:class:`TickInputs` knows, for every :class:`~lexstack.compiler.lowering.ParamSlot`,
how to compute it from the robot state, the sensor readings, the references and
the controller's model (a pinocchio model that may carry inertial errors — the
simulator keeps the true one). The runtime calls :meth:`TickInputs.pack` every tick.

Frames: world-aligned Jacobians (pinocchio LOCAL_WORLD_ALIGNED); J̇v is the
classical acceleration of the frame at v̇ = 0.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .robots import RobotModel
from .stack import CompiledStack


def perturbed_model(robot: RobotModel, mass_error: np.ndarray | None = None,
                    com_error: np.ndarray | None = None) -> pin.Model:
    """A copy of the robot's pinocchio model with per-body relative mass errors (nb,) and CoM
    offsets (nb, 3, body frame, m). Rotational inertia about the CoM scales with the mass."""
    model = robot.model.copy()
    for j in range(1, model.njoints):
        I = model.inertias[j]
        scale = 1.0 + (mass_error[j - 1] if mass_error is not None else 0.0)
        lever = np.asarray(I.lever) + (com_error[j - 1] if com_error is not None else 0.0)
        model.inertias[j] = pin.Inertia(I.mass * scale, lever, np.asarray(I.inertia) * scale)
    return model


def support_polygon(points_xy: np.ndarray, margin: float, rows: int) -> tuple[np.ndarray, np.ndarray]:
    """Half-planes B x ≤ b (outward unit normals) of the convex hull of ``points_xy``, shrunk by
    ``margin``, padded to ``rows`` with (0, +inf)."""
    pts = sorted(map(tuple, np.round(points_xy, 12)))
    pts = list(dict.fromkeys(pts))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    hull = lower[:-1] + upper[:-1]          # counter-clockwise
    B = np.zeros((rows, 2))
    b = np.full(rows, np.inf)
    for i in range(len(hull)):
        a, c = np.asarray(hull[i]), np.asarray(hull[(i + 1) % len(hull)])
        e = c - a
        n = np.array([e[1], -e[0]])
        norm = np.linalg.norm(n)
        if norm < 1e-12 or i >= rows:
            continue
        n /= norm
        B[i] = n
        b[i] = n @ a - margin
    return B, b


class _Tick:
    """What one tick's parameters are computed from."""

    __slots__ = ("q", "v", "sensors", "refs", "targets", "M")

    def __init__(self, q, v, sensors, refs, targets, M):
        self.q, self.v, self.sensors, self.refs, self.targets, self.M = q, v, sensors, refs, targets, M


class TickInputs:
    """Computes the packed parameter vector of a compiled stack from state, sensors and references."""

    def __init__(self, compiled: CompiledStack, robot: RobotModel, model: pin.Model | None = None):
        self.compiled = compiled
        self.robot = robot
        self.model = model if model is not None else robot.model
        compiled.check_controller_model(self.model)
        self.data = self.model.createData()
        self.sources = {p.source for p in compiled.params}
        self.torque = compiled.mode == "torque"
        self.frames = sorted({s.split(":")[1] for s in self.sources if s.startswith("frame:")})
        self.contacts = sorted({s.split(":")[1] for s in self.sources if s.startswith("contact:")})
        self.polygons = compiled.extras.get("polygons", {})
        self.robust = {label: list(joints) for label, joints in compiled.extras.get("robust", {}).items()}
        frames = set(self.frames) | {compiled.contacts[c]["frame"] for c in self.contacts}
        for info in self.polygons.values():
            frames |= set(info["frames"].values())
        self._frame_ids = {f: robot.frame_id(f) for f in frames}
        self.com_initial: np.ndarray | None = None
        self._buffer = np.zeros(compiled.n_params)
        self._lower_triangle = np.tril_indices(self.model.nv, -1)
        self._tick_cache: dict = {}
        self._getters = [(*compiled.param_offsets[slot.name], self._getter(slot)) for slot in compiled.params]
        self._link_consts: dict = {}
        self._polygon_memo: dict = {}

    def set_model(self, model: pin.Model) -> None:
        """Use another controller model (e.g. one with inertial errors for a trial).

        Raises :class:`~lexstack.compiler.stack.ModelMismatchError` when the stack baked the
        inertias of another model into its rows at compile time."""
        self.compiled.check_controller_model(model)
        self.model = model
        self.data = model.createData()
        self._lower_triangle = np.tril_indices(model.nv, -1)
        self._link_consts = {}

    def reset(self, q: np.ndarray) -> None:
        """Things fixed at the start of a run: the initial CoM and contact frame poses."""
        self.com_initial = np.array(pin.centerOfMass(self.model, self.data, q))
        pin.framesForwardKinematics(self.model, self.data, q)
        self.initial_pose = {f: (self.data.oMf[fid].translation.copy(), self.data.oMf[fid].rotation.copy())
                             for f, fid in self._frame_ids.items()}

    def _getter(self, slot):
        """A function of the tick context giving this slot's value."""
        src = slot.source
        kind, _, rest = src.partition(":")
        if src == "q":
            return lambda c: c.q
        if src == "v":
            return lambda c: c.v
        if kind == "sensor":
            return lambda c: c.sensors[rest]
        if kind == "ref_q":
            return lambda c: c.refs[rest][0]
        if kind == "ref_v":
            return lambda c: c.refs[rest][1]
        if kind == "target_p":
            return lambda c: c.targets[rest][0]
        if kind == "target_R":
            return lambda c: c.targets[rest][1]
        if src == "com_initial":
            return lambda c: self.com_initial
        if src == "model:M":
            return lambda c: c.M
        if src == "model:h":
            return lambda c: self.data.nle
        if src == "model:com":
            return lambda c: self.data.com[0]
        if src == "model:J_com":
            return lambda c: self.data.Jcom
        if src == "model:dJcom_v":
            return lambda c: self.data.acom[0]
        if kind in ("contact", "frame"):
            name, _, what = rest.partition(":")
            frame = self.compiled.contacts[name]["frame"] if kind == "contact" else name
            return lambda c: self._frame_quantity(frame, what, c.q)
        if kind == "polygon":
            label, _, what = rest.partition(":")
            rows = slot.rows
            return lambda c: self._polygon(label, what, rows)
        if kind == "links":
            return lambda c: self._links(rest)
        raise KeyError(f"no provider for parameter source '{src}'")

    def _context(self, q, v, sensors, refs, targets) -> "_Tick":
        model, data = self.model, self.data
        self._tick_cache = {}
        M = None
        if self.torque:
            # computeAllTerms leaves the joint placements, the Jacobians, the CoM and its velocity,
            # and the accelerations of v̇ = 0 (what J̇v is read from) in data; frames need updating.
            # It fills only the upper triangle of M.
            pin.computeAllTerms(model, data, q, v)
            pin.updateFramePlacements(model, data)
            M = data.M.copy()
            lower = self._lower_triangle
            M[lower] = M.T[lower]
        return _Tick(q, v, sensors, refs, targets, M)

    def values(self, q: np.ndarray, v: np.ndarray, sensors: dict[str, np.ndarray],
               refs: dict[str, tuple[np.ndarray, np.ndarray]],
               targets: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
        """Every parameter by name (see :class:`~lexstack.compiler.lowering.ParamSlot`)."""
        ctx = self._context(q, v, sensors, refs, targets)
        return {slot.name: get(ctx) for slot, (_, _, get) in zip(self.compiled.params, self._getters)}

    def pack(self, q, v, sensors, refs, targets) -> np.ndarray:
        """The packed parameter vector (column-major matrices), filled slot by slot."""
        ctx = self._context(q, v, sensors, refs, targets)
        p = self._buffer
        for a, b, get in self._getters:
            p[a:b] = np.ravel(get(ctx), order="F")
        return p

    # -- providers -----------------------------------------------------------------------
    def _frame_quantity(self, frame: str, what: str, q: np.ndarray) -> np.ndarray:
        fid = self._frame_ids[frame]
        model, data = self.model, self.data
        if what == "p":
            return data.oMf[fid].translation
        if what == "R":
            return data.oMf[fid].rotation
        if what == "J":
            return pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        if what == "dJv":
            a = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            return np.concatenate([a.linear, a.angular])
        if what == "p0":
            return self.initial_pose[frame][0]
        if what == "R0":
            return self.initial_pose[frame][1]
        raise KeyError(what)

    def _polygon(self, label: str, what: str, rows: int) -> np.ndarray:
        key = ("polygon", label)
        if key not in self._tick_cache:
            self._tick_cache[key] = self._compute_polygon(label, rows)
        B, b, z = self._tick_cache[key]
        return {"B": B, "b": b, "z": z}[what]

    def _compute_polygon(self, label: str, rows: int):
        info = self.polygons[label]
        pts = []
        for c, frame in info["frames"].items():
            M = self.data.oMf[self._frame_ids[frame]]
            for corner in info["corners"][c]:
                pts.append(M.act(np.asarray(corner, dtype=float)))
        pts = np.array(pts)
        # the feet rarely move: reuse the hull while the corners stay within 0.1 mm of where it was
        # computed (far below the polygon margin)
        key = (label, np.round(pts, 4).tobytes())
        memo = self._polygon_memo.get(label)
        if memo is not None and memo[0] == key:
            return memo[1]
        B, b = support_polygon(pts[:, :2], info["margin"], rows)
        result = (B, b, np.array([pts[:, 2].mean()]))
        self._polygon_memo[label] = (key, result)
        return result

    def _links(self, spec: str) -> np.ndarray:
        label, _, what = spec.partition(":")
        key = ("links", label)
        if key not in self._tick_cache:
            joints = self.robust[label]
            data = self.data
            if label not in self._link_consts:
                # the controller's model: the polytopes of the robust bound are centred on it
                masses = np.array([self.model.inertias[j].mass for j in joints])
                levers = np.array([np.asarray(self.model.inertias[j].lever) for j in joints]).reshape(-1, 3)
                total = float(sum(i.mass for i in self.model.inertias))
                self._link_consts[label] = (masses, levers, masses[:, None] * levers, total,
                                            np.array([total - masses.sum()]))
            masses, levers, mlevers, total, certain_m = self._link_consts[label]
            oMi = data.oMi
            # one homogeneous matrix per link is ~3× faster than reading translation and rotation
            H = np.array([oMi[j].homogeneous for j in joints]).reshape(-1, 4, 4)
            P = H[:, :3, 3]
            Rs = H[:, :3, :3]
            # Σ m_j c_j (world) over the certain links = M c − Σ_uncertain m_j (p_j + R_j c_j)
            uncertain = masses @ P + np.einsum("lij,lj->i", Rs, mlevers)
            certain = total * np.asarray(data.com[0]) - uncertain
            self._tick_cache[key] = {"p": P.T, "R": Rs.transpose(1, 0, 2).reshape(3, -1),
                                     "m": masses, "c": levers.T, "certain_N": certain, "certain_m": certain_m}
        return self._tick_cache[key][what]
