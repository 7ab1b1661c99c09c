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


class TickInputs:
    """Computes the packed parameter vector of a compiled stack from state, sensors and references."""

    def __init__(self, compiled: CompiledStack, robot: RobotModel, model: pin.Model | None = None):
        self.compiled = compiled
        self.robot = robot
        self.model = model if model is not None else robot.model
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
        self._plan = []
        for slot in compiled.params:
            kind, _, rest = slot.source.partition(":")
            self._plan.append((compiled.param_offsets[slot.name], kind, rest))

    def set_model(self, model: pin.Model) -> None:
        """Use another controller model (e.g. one with inertial errors for a trial)."""
        self.model = model
        self.data = model.createData()

    def reset(self, q: np.ndarray) -> None:
        """Things fixed at the start of a run (the initial CoM)."""
        self.com_initial = np.array(pin.centerOfMass(self.model, self.data, q))

    def values(self, q: np.ndarray, v: np.ndarray, sensors: dict[str, np.ndarray],
               refs: dict[str, tuple[np.ndarray, np.ndarray]],
               targets: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
        """Every parameter by name (see :class:`~lexstack.compiler.lowering.ParamSlot`)."""
        out: dict[str, np.ndarray] = {}
        model, data = self.model, self.data
        if self.torque:
            pin.computeAllTerms(model, data, q, v)
            M = data.M
            M = np.triu(M) + np.triu(M, 1).T
            pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
            pin.updateFramePlacements(model, data)
            pin.centerOfMass(model, data, q, v, np.zeros(model.nv))
        for slot in self.compiled.params:
            src = slot.source
            kind, _, rest = src.partition(":")
            if src == "q":
                val = q
            elif src == "v":
                val = v
            elif kind == "sensor":
                val = sensors[rest]
            elif kind == "ref_q":
                val = refs[rest][0]
            elif kind == "ref_v":
                val = refs[rest][1]
            elif kind == "target_p":
                val = targets[rest][0]
            elif kind == "target_R":
                val = targets[rest][1]
            elif src == "com_initial":
                val = self.com_initial
            elif src == "model:M":
                val = M
            elif src == "model:h":
                val = data.nle
            elif src == "model:com":
                val = data.com[0]
            elif src == "model:J_com":
                val = data.Jcom
            elif src == "model:dJcom_v":
                val = data.acom[0]
            elif kind in ("contact", "frame"):
                name, _, what = rest.partition(":")
                frame = self.compiled.contacts[name]["frame"] if kind == "contact" else name
                val = self._frame_quantity(frame, what, q)
            elif kind == "polygon":
                label, _, what = rest.partition(":")
                val = self._polygon(label, what, slot.rows)
            elif kind == "links":
                val = self._links(rest)
            else:
                raise KeyError(f"no provider for parameter source '{src}'")
            out[slot.name] = val
        return out

    def pack(self, q, v, sensors, refs, targets) -> np.ndarray:
        """The packed parameter vector (column-major matrices), without building a dict when possible."""
        if self.torque:
            return self.compiled.pack(self.values(q, v, sensors, refs, targets))
        # velocity mode: every slot is a vector copied straight from the inputs
        p = self._buffer
        for (a, b), src, key in self._plan:
            if src == "q":
                p[a:b] = q
            elif src == "v":
                p[a:b] = v
            elif src == "sensor":
                p[a:b] = sensors[key]
            elif src == "ref_q":
                p[a:b] = refs[key][0]
            elif src == "ref_v":
                p[a:b] = refs[key][1]
            else:
                return self.compiled.pack(self.values(q, v, sensors, refs, targets))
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
        raise KeyError(what)

    def _polygon(self, label: str, what: str, rows: int) -> np.ndarray:
        info = self.polygons[label]
        pts = []
        for c, frame in info["frames"].items():
            M = self.data.oMf[self._frame_ids[frame]]
            for corner in info["corners"][c]:
                pts.append(M.act(np.asarray(corner, dtype=float)))
        pts = np.array(pts)
        if what == "z":
            return np.array([pts[:, 2].mean()])
        B, b = support_polygon(pts[:, :2], info["margin"], rows)
        return B if what == "B" else b

    def _links(self, spec: str) -> np.ndarray:
        label, _, what = spec.partition(":")
        joints = self.robust[label]
        data, model = self.data, self.model
        if what == "p":
            return np.array([data.oMi[j].translation for j in joints]).T.reshape(3, -1)
        if what == "R":
            return np.hstack([data.oMi[j].rotation for j in joints]) if joints else np.zeros((3, 0))
        if what == "certain_N":
            acc = np.zeros(3)
            skip = set(joints)
            for j in range(1, model.njoints):
                if j in skip:
                    continue
                I = model.inertias[j]
                acc += I.mass * data.oMi[j].act(np.asarray(I.lever))
            return acc
        raise KeyError(what)
