"""Robot models, loaded offline into pinocchio from the ``example-robot-data`` pip package.

A :class:`RobotModel` wraps a ``pinocchio.Model`` (nominal inertial parameters)
with what the rest of lexstack asks of it: link, frame and joint names, the
actuated joints (everything but a free-flyer root), limits, and SRDF reference
postures. Configuration vectors follow pinocchio's order; for a floating base
q = (base position xyz [m], base quaternion xyzw, joints...) and v = (base linear
velocity [m/s] in the base frame, base angular velocity [rad/s], joints...).
"""
from __future__ import annotations

import importlib.metadata
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from lexstack.compiler.mjcf import pinocchio_mjcf
from lexstack.dsl.errors import LexstackError


@dataclass(frozen=True)
class RobotAsset:
    """Where a named robot's files sit: inside the example-robot-data package, or (``bundled``)
    among lexstack's own robot files (specs/robots/)."""

    urdf: str
    srdf: str | None
    base: str  # the base the model is normally used with
    description: str
    #: the robot file's format: "urdf" or "mjcf"
    format: str = "urdf"
    bundled: bool = False
    #: joint velocity limits [rad/s] the file cannot hold (MJCF has none), in joint order
    velocity_limits: tuple[float, ...] | None = None
    #: joint torque limits [N m] where the file's are not the actuators' (one value: every joint)
    effort_limits: tuple[float, ...] | None = None


#: model names usable as ``robot <name>``; paths are relative to example-robot-data's robots/
ASSETS: dict[str, RobotAsset] = {
    "ur3": RobotAsset("ur_description/urdf/ur3_robot.urdf", None, "fixed", "Universal Robots UR3, 6-dof arm"),
    "ur5": RobotAsset("ur_description/urdf/ur5_robot.urdf", "ur_description/srdf/ur5.srdf", "fixed",
                      "Universal Robots UR5, 6-dof arm (thesis chapter 2)"),
    "ur10": RobotAsset("ur_description/urdf/ur10_robot.urdf", None, "fixed", "Universal Robots UR10, 6-dof arm"),
    "panda": RobotAsset("panda_description/urdf/panda.urdf", "panda_description/srdf/panda.srdf", "fixed",
                        "Franka Emika Panda: 9 joints, the 7 of the arm and the 2 gripper fingers "
                        "(panda_finger_joint1/2, prismatic)"),
    "kinova": RobotAsset("kinova_description/robots/kinova.urdf", "kinova_description/srdf/kinova.srdf", "fixed",
                         "Kinova Jaco 2 (j2s6s200), 6 joints of which 3 continuous (no limits); COLLADA meshes"),
    "talos": RobotAsset("talos_data/robots/talos_reduced.urdf", "talos_data/srdf/talos.srdf", "floating",
                        "PAL Talos humanoid, reduced model (stands in for HRP-2, thesis chapter 3)"),
    "solo12": RobotAsset("solo_description/robots/solo12.urdf", "solo_description/srdf/solo.srdf", "floating",
                         "ODRI Solo12 quadruped, 12 joints (3 per leg), 2.5 kg; its feet are point contacts "
                         "(FL_FOOT, FR_FOOT, HL_FOOT, HR_FOOT); torque limits 2.7 N m, the actuators' peak "
                         "(the URDF's 1000 N m are none)", effort_limits=(2.7,)),
    "fr3": RobotAsset("fr3.xml", None, "fixed", "Franka Research 3, 7-dof arm without a hand (lexstack's MJCF of "
                      "the values Franka publishes in its URDF)", "mjcf", True,
                      velocity_limits=(2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26)),
}


class RobotDataError(LexstackError, RuntimeError):
    """The example-robot-data package or one of its files cannot be found."""


class ControllerModelError(LexstackError, ValueError):
    """A model given to the controller is not of its robot, or has inertial values no body can have."""


def check_controller_model(robot: "RobotModel", model: pin.Model) -> None:
    """Refuse a controller model (``pinocchio.Model``) that is not a model of ``robot`` — other joints,
    in name, order or size — or in which a moving body has a non-finite or negative mass, a zero mass
    where the robot file's body has one, a non-finite centre of mass, or a rotational inertia (about
    its centre of mass, body frame) that is not finite and positive semi-definite."""
    if model is robot.model:
        return
    ours = robot.model
    if (model.nq, model.nv, tuple(model.names)) != (ours.nq, ours.nv, tuple(ours.names)):
        diff = next((f"joint {j} is '{a}' where the robot's is '{b}'" for j, (a, b) in
                     enumerate(zip(model.names, ours.names)) if a != b), None)
        raise ControllerModelError(
            f"the controller model is not a model of robot '{robot.name}': {model.njoints - 1} joints, nq "
            f"{model.nq}, nv {model.nv} where the robot has {ours.njoints - 1}, nq {ours.nq}, nv {ours.nv}"
            + (f"; {diff}" if diff else ""))
    for j in range(1, model.njoints):
        inertia, own = model.inertias[j], ours.inertias[j]
        mass, lever, rot = float(inertia.mass), np.asarray(inertia.lever), np.asarray(inertia.inertia)
        where = f"the controller model's body of joint '{model.names[j]}'"
        if not math.isfinite(mass) or mass < 0.0 or (mass == 0.0 and own.mass > 0.0):
            raise ControllerModelError(f"{where} has mass {mass:g} kg (the robot file's: {own.mass:g} kg): a "
                                       f"body's mass must be finite and positive")
        if not np.isfinite(lever).all():
            raise ControllerModelError(f"{where} has its centre of mass at {lever.tolist()}: it must be finite")
        if not np.isfinite(rot).all() or np.linalg.eigvalsh(0.5 * (rot + rot.T)).min() < -1e-12 * max(
                1.0, float(np.abs(rot).max())):
            raise ControllerModelError(f"{where} has rotational inertia {np.round(rot, 6).tolist()} kg m²: it "
                                       f"must be finite and positive semi-definite")


@lru_cache(maxsize=1)
def robots_dir() -> Path:
    """The ``robots/`` folder of the installed example-robot-data package."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        raise RobotDataError("the 'example-robot-data' package is not installed (pip install example-robot-data)") \
            from None
    for f in files:
        s = str(f)
        if s.endswith("ur_description/urdf/ur5_robot.urdf"):
            return Path(f.locate()).resolve().parents[2]
    raise RobotDataError("example-robot-data is installed but its robots/ folder was not found")


def package_dirs() -> list[str]:
    """Directories that resolve ``package://example-robot-data/...`` mesh URIs."""
    return [str(robots_dir().parent.parent)]


def bundled_robot_path(name: str) -> Path:
    """One of lexstack's own robot files (specs/robots/, installed as lexstack.specs.robots)."""
    p = Path(__file__).resolve().parent.parent / "specs" / "robots" / name
    if not p.exists():
        from importlib.resources import files
        p = Path(str(files("lexstack.specs.robots") / name))
    if not p.exists():
        raise RobotDataError(f"missing bundled robot file {name}")
    return p


def is_mjcf(path: str | Path) -> bool:
    """Whether a robot file is MJCF (its root element is <mujoco>), whatever its suffix."""
    import xml.etree.ElementTree as ET
    try:
        for _, element in ET.iterparse(str(path), events=("start",)):
            return element.tag == "mujoco"
    except (ET.ParseError, OSError):
        return False
    return False


def robot_file_problems(robot: "RobotModel") -> tuple[list[str], list[str]]:
    """(errors, warnings) about a robot file that would fail later or mislead: a moving link
    without positive finite mass (MuJoCo refuses to simulate it), a joint whose lower limit is
    above its upper one, joint velocity or effort limits of 0 in the file (no limit, as
    :class:`RobotModel` reads them: the spec's own limits are then the only ones)."""
    errors, warnings = [], []
    m = robot.model
    links = robot.body_frame_of_joint_child()
    first = 1 if not robot.floating else 2
    for jid in range(first, m.njoints):
        joint, link = m.names[jid], links.get(jid, m.names[jid])
        mass = float(m.inertias[jid].mass)
        if not (math.isfinite(mass) and mass > 0):
            errors.append(f"link '{link}' (joint '{joint}') has mass {mass:g}: a moving link needs a positive mass "
                          f"(MuJoCo refuses to simulate it) — give it one in the robot file")
        jm = m.joints[jid]
        if jm.nq == 1:                      # a revolute or prismatic joint (continuous ones have no limits)
            lo, hi = float(m.lowerPositionLimit[jm.idx_q]), float(m.upperPositionLimit[jm.idx_q])
            if lo > hi:
                errors.append(f"joint '{joint}' has its lower limit {lo:g} above its upper limit {hi:g}")
            elif lo == hi:
                warnings.append(f"joint '{joint}' has a position range of zero width ([{lo:g}, {hi:g}]): a "
                                f"joint_limits task would hold it there")
    for joint, what in robot.zero_limits:
        unit, task = ("rad/s", "velocity_limits") if what == "velocity" else ("N m", "torque_limits")
        warnings.append(f"joint '{joint}' has {'an' if what[0] in 'aeiou' else 'a'} {what} limit of 0 {unit} in the "
                        f"robot file: lexstack reads it as "
                        f"none (a {task} task then needs its own max)")
    return errors, warnings


def asset_path(relative: str) -> Path:
    p = robots_dir() / relative
    if not p.exists():
        raise RobotDataError(f"missing robot file {p}")
    return p


def inertia_hash(model: pin.Model) -> str:
    """A content hash of every body's inertial parameters (mass, CoM, rotational inertia),
    exact to the bit: two models with the same hash give the same dynamics terms."""
    import hashlib
    h = hashlib.sha256()
    for inertia in model.inertias:
        h.update(np.ascontiguousarray(inertia.toDynamicParameters(), dtype=np.float64).tobytes())
    return h.hexdigest()


class RobotModel:
    """A robot loaded into pinocchio, with names and limits for resolution and lowering."""

    def __init__(self, name: str, path: Path, srdf_path: Path | None, floating: bool, fmt: str = "urdf"):
        self.name = name
        #: the robot file, and its format ("urdf" or "mjcf", as the spec's keyword says)
        self.path = Path(path)
        self.format = fmt
        self.srdf_path = Path(srdf_path) if srdf_path is not None else None
        self.floating = floating
        if fmt not in ("urdf", "mjcf"):
            raise RobotDataError(f"unknown robot file format '{fmt}' (urdf or mjcf)")
        build = pin.buildModelFromMJCF if fmt == "mjcf" else pin.buildModelFromUrdf
        #: the file pinocchio reads: the robot file, or for MJCF its flat copy (lexstack.compiler.mjcf)
        self.pinocchio_path = pinocchio_mjcf(path) if fmt == "mjcf" else self.path
        try:
            if floating and fmt == "mjcf":
                # with a root joint pinocchio's MJCF reader also returns the file's constraint models
                built = build(str(self.pinocchio_path), pin.JointModelFreeFlyer(), "root_joint")
                self.model: pin.Model = built[0] if isinstance(built, tuple) else built
            elif floating:
                self.model = build(str(self.pinocchio_path), pin.JointModelFreeFlyer())
            else:
                self.model = build(str(self.pinocchio_path))
        except (ValueError, RuntimeError) as exc:
            raise RobotDataError(f"pinocchio cannot read {fmt.upper()} file {path}: {exc}") from None
        self._joint_names = tuple(n for j, n in zip(self.model.joints, self.model.names) if n != "universe"
                                  and j.nv > 0 and not (floating and n == self.model.names[1]))
        # per actuated joint: where it sits in q and v, and whether pinocchio stores it as (cos, sin)
        first = 2 if floating else 1
        joints = [self.model.joints[j] for j in range(first, self.model.njoints) if self.model.joints[j].nv > 0]
        self.joint_iq = np.array([j.idx_q for j in joints], dtype=int)
        self.joint_iv = np.array([j.idx_v for j in joints], dtype=int)
        self.continuous = np.array([j.nq == 2 and j.nv == 1 for j in joints], dtype=bool)
        unsupported = [self.model.names[j.id] for j in joints if not (j.nv == 1 and j.nq in (1, 2))]
        if unsupported:
            raise RobotDataError(f"robot '{name}': joints {', '.join(unsupported)} have several degrees of freedom "
                                 f"(spherical, planar...): only revolute, prismatic and continuous joints are "
                                 f"supported")
        self.postures: dict[str, np.ndarray] = {}
        #: (joint, "velocity" | "effort") whose limit the file gives as 0, read as none (inf): a file
        #: that means "no limit" by 0 (as many do) would otherwise hold the joint still
        self.zero_limits: list[tuple[str, str]] = []
        limits = {"velocity": np.array(self.model.velocityLimit), "effort": np.array(self.model.effortLimit)}
        for jid in range(2 if floating else 1, self.model.njoints):
            jm = self.model.joints[jid]
            for what, arr in limits.items():
                span = arr[jm.idx_v: jm.idx_v + jm.nv]
                if jm.nv and np.all(span == 0):
                    self.zero_limits.append((self.model.names[jid], what))
                    span[:] = np.inf
        self.model.velocityLimit, self.model.effortLimit = limits["velocity"], limits["effort"]
        if self.srdf_path is not None:
            self.postures = _srdf_states(self.model, self.srdf_path)
            if _has_rotor_params(self.srdf_path):
                # motor rotors reflected through the gears: armature = I_rotor · ratio² on each joint
                pin.loadRotorParameters(self.model, str(self.srdf_path))

    @property
    def urdf_path(self) -> Path:
        """The robot file (URDF or MJCF, see :attr:`format`)."""
        return self.path

    def collision_geometry(self) -> "pin.GeometryModel":
        """The robot file's collision geometry as pinocchio reads it (meshes resolved)."""
        if self.format == "mjcf":
            return pin.buildGeomFromMJCF(self.model, str(self.pinocchio_path), pin.GeometryType.COLLISION)
        return pin.buildGeomFromUrdf(self.model, str(self.path), pin.GeometryType.COLLISION,
                                     package_dirs=package_dirs())

    # -- names ------------------------------------------------------------------------
    @property
    def links(self) -> list[str]:
        """Body frames (URDF links), including fixed-joint children."""
        return [f.name for f in self.model.frames if f.type == pin.FrameType.BODY and f.name != "universe"]

    @property
    def frames(self) -> list[str]:
        return [f.name for f in self.model.frames if f.name != "universe"]

    @property
    def joints(self) -> list[str]:
        """Actuated joints in model order (no root / free-flyer joint)."""
        return list(self._joint_names)

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def n_actuated(self) -> int:
        return self.model.nv - (6 if self.floating else 0)

    @property
    def base_nq(self) -> int:
        return 7 if self.floating else 0

    @property
    def base_nv(self) -> int:
        return 6 if self.floating else 0

    def joint_index(self, name: str) -> int:
        """Index of an actuated joint among the actuated joints."""
        return self.joints.index(name)

    def frame_id(self, name: str) -> int:
        """The id of the frame called ``name``: its body frame where a joint frame has the same name
        (MJCF files often name a joint after its body), else the one frame of that name."""
        for kind in (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT):
            if self.model.existFrame(name, kind):
                return self.model.getFrameId(name, kind)
        try:
            fid = self.model.getFrameId(name)
        except ValueError:
            raise KeyError(name) from None
        if fid >= len(self.model.frames):
            raise KeyError(name)
        return fid

    def body_frame_of_joint_child(self) -> dict[int, str]:
        """For each joint id, the name of the first body frame attached to it."""
        out: dict[int, str] = {}
        for f in self.model.frames:
            if f.type == pin.FrameType.BODY and f.parentJoint not in out:
                out[f.parentJoint] = f.name
        return out

    # -- joint positions: one value per actuated joint ----------------------------------
    def joint_positions(self, q: np.ndarray) -> np.ndarray:
        """The actuated joints' positions [rad or m] from a full pinocchio q: a continuous
        joint's angle is atan2(sin, cos) of its two entries."""
        out = np.asarray(q, dtype=float)[self.joint_iq]
        if self.continuous.any():
            iq = self.joint_iq[self.continuous]
            out[self.continuous] = np.arctan2(q[iq + 1], q[iq])
        return out

    # -- limits -----------------------------------------------------------------------
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the actuated joints [rad or m]; ±inf for continuous joints."""
        lo = np.asarray(self.model.lowerPositionLimit, dtype=float)[self.joint_iq].copy()
        hi = np.asarray(self.model.upperPositionLimit, dtype=float)[self.joint_iq].copy()
        lo[self.continuous], hi[self.continuous] = -np.inf, np.inf
        return lo, hi

    def velocity_limits(self) -> np.ndarray:
        """Actuated joint velocity limits [rad/s or m/s]."""
        return np.asarray(self.model.velocityLimit)[self.base_nv:].copy()

    def armature(self) -> np.ndarray:
        """Reflected rotor inertia of the actuated joints [kg m²] (0 without SRDF rotor parameters)."""
        return np.asarray(self.model.armature)[self.base_nv:].copy()

    def effort_limits(self) -> np.ndarray:
        """Actuated joint torque limits [N m or N]."""
        return np.asarray(self.model.effortLimit)[self.base_nv:].copy()

    def neutral(self) -> np.ndarray:
        return pin.neutral(self.model)

    def configuration(self, actuated: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """A full q from the actuated joints' positions (n_actuated) [rad or m] and (floating base)
        a 7-vector base pose; continuous joints become (cos, sin)."""
        q = self.neutral()
        if self.floating:
            q[:7] = base if base is not None else q[:7]
        actuated = np.asarray(actuated, dtype=float)
        if actuated.shape != (self.n_actuated,):
            raise RobotDataError(f"robot '{self.name}' has {self.n_actuated} actuated joints, got {actuated.shape} "
                                 f"values")
        plain = ~self.continuous
        q[self.joint_iq[plain]] = actuated[plain]
        if self.continuous.any():
            iq = self.joint_iq[self.continuous]
            q[iq], q[iq + 1] = np.cos(actuated[self.continuous]), np.sin(actuated[self.continuous])
        return q

    def posture(self, state: str) -> np.ndarray:
        """Full q of an SRDF group state."""
        return self.postures[state].copy()

    def collision_mesh_vertices(self) -> dict[str, np.ndarray]:
        """Resolved mesh file -> its vertices (k×3, mesh frame, unscaled) for every collision mesh
        of the URDF, read by pinocchio's mesh loader (which reads formats MuJoCo does not)."""
        geoms = self.collision_geometry()
        out: dict[str, np.ndarray] = {}
        for go in geoms.geometryObjects:
            path = getattr(go, "meshPath", "")
            geom = go.geometry
            # a triangle mesh's vertices, or a convex mesh's points (pinocchio reads some files as convex)
            points = geom.vertices() if hasattr(geom, "vertices") else geom.points() if hasattr(geom, "points") \
                else None
            if path and points is not None:
                scale = np.asarray(go.meshScale, dtype=float)
                out[str(Path(path).resolve())] = np.asarray(points, dtype=float) / np.where(scale, scale, 1)
        return out

    def describe(self) -> dict:
        """What a spec author needs without opening pinocchio: joints in order with type, limits and
        the mass of the body each moves (fixed children merged), links with their collision
        geometry, every frame, the SRDF states (as joint
        positions). JSON-able; lengths in m, angles in rad."""
        lo, hi = self.position_limits()
        vmax, effort = self.velocity_limits(), self.effort_limits()
        joints = []
        for i, name in enumerate(self.joints):
            jm = self.model.joints[self.model.getJointId(name)]
            kind = "continuous" if self.continuous[i] else jm.shortname().replace("JointModel", "")
            joints.append({"index": i, "name": name, "type": kind,
                           "lower": None if np.isinf(lo[i]) else float(lo[i]),
                           "upper": None if np.isinf(hi[i]) else float(hi[i]),
                           "velocity": float(vmax[i]), "effort": float(effort[i]),
                           "moved_mass": float(self.model.inertias[self.model.getJointId(name)].mass)})
        try:
            geoms = self.collision_geometry().geometryObjects
        except (ValueError, RuntimeError):
            geoms = []
        collision: dict[str, list[str]] = {}
        for go in geoms:
            link = self.model.frames[go.parentFrame].name
            shape = type(go.geometry).__name__
            what = Path(go.meshPath).name if getattr(go, "meshPath", "") else shape
            collision.setdefault(link, []).append(what)
        links = [{"name": f.name, "joint": self.model.names[f.parentJoint], "collision": collision.get(f.name, [])}
                 for f in self.model.frames if f.type == pin.FrameType.BODY and f.name != "universe"]
        return {"name": self.name, "file": str(self.urdf_path), "base": "floating" if self.floating else "fixed",
                "nq": self.nq, "nv": self.nv, "joints": joints, "links": links, "frames": self.frames,
                "states": {k: [float(x) for x in self.joint_positions(q)] for k, q in self.postures.items()},
                "total_mass": float(sum(i.mass for i in self.model.inertias))}


def _has_rotor_params(srdf: Path) -> bool:
    return ET.parse(str(srdf)).getroot().find("rotor_params") is not None


def _srdf_states(model: pin.Model, srdf: Path) -> dict[str, np.ndarray]:
    """SRDF ``group_state`` postures as full configuration vectors (unknown joints ignored)."""
    tree = ET.parse(str(srdf))
    out = {}
    for gs in tree.getroot().iter("group_state"):
        q = pin.neutral(model)
        for j in gs.iter("joint"):
            name = j.get("name")
            if not model.existJointName(name):
                continue
            jid = model.getJointId(name)
            joint = model.joints[jid]
            vals = np.array([float(x) for x in j.get("value").split()])
            if joint.nq == 2 and joint.nv == 1 and vals.size == 1:        # a continuous joint's angle
                vals = np.array([np.cos(vals[0]), np.sin(vals[0])])
            if vals.size != joint.nq:
                continue
            q[joint.idx_q: joint.idx_q + joint.nq] = vals
        out[gs.get("name")] = q
    return out


@lru_cache(maxsize=16)
def _load_cached(name: str, path: str, srdf: str | None, floating: bool, fmt: str = "urdf") -> RobotModel:
    return RobotModel(name, Path(path), Path(srdf) if srdf else None, floating, fmt)


def load_robot(model: str | None = None, urdf: str | Path | None = None, srdf: str | Path | None = None,
               floating: bool = False, mjcf: str | Path | None = None) -> RobotModel:
    """Load a named example-robot-data model, a URDF file or an MJCF file (cached)."""
    if model is not None:
        if model not in ASSETS:
            raise KeyError(model)
        a = ASSETS[model]
        srdf_path = str(asset_path(a.srdf)) if a.srdf and srdf is None else (str(srdf) if srdf else None)
        path = bundled_robot_path(a.urdf) if a.bundled else asset_path(a.urdf)
        robot = _load_cached(model, str(path), srdf_path, floating, a.format)
        if a.velocity_limits is not None:
            robot.model.velocityLimit[robot.base_nv:] = np.asarray(a.velocity_limits)
        if a.effort_limits is not None:
            robot.model.effortLimit[robot.base_nv:] = np.asarray(a.effort_limits)
        return robot
    if mjcf is not None:
        return _load_cached(Path(mjcf).stem, str(Path(mjcf).resolve()), str(srdf) if srdf else None, floating,
                            "mjcf")
    if urdf is None:
        raise RobotDataError("load_robot needs a model name, a URDF or an MJCF file")
    return _load_cached(Path(urdf).stem, str(Path(urdf).resolve()), str(srdf) if srdf else None, floating)
