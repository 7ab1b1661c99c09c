"""MuJoCo worlds built from the robot's URDF plus what the spec and scenario add (via MjSpec).

* The URDF is read by MuJoCo with its visual elements stripped and ``package://`` mesh
  URIs resolved into the example-robot-data folder; links stay separate bodies
  (``fusestatic="false"``) so every URDF link (tool0, sole frames...) is a body.
* Collision meshes MuJoCo cannot decode (COLLADA ``.dae``, ASCII STL) are replaced by their
  vertices as read by pinocchio's mesh loader — MuJoCo collides with a mesh's convex
  hull anyway — with a warning.
* An MJCF robot file is read as :mod:`lexstack.compiler.mjcf` flattens it (includes, asset
  folders, any suffix); its own actuators and sensors are replaced by lexstack's, and its
  ``<option>`` (timestep, integrator, gravity, contact flags and parameters...) by MuJoCo's
  defaults with lexstack's timestep and integrator, with a warning naming what it set: the
  controller's model knows nothing of them.
* Robot geoms are in geom group 3, transparent and without materials (drawn only by the video,
  which makes them opaque for its frames): MuJoCo's rays skip a geom whose colour — its
  material's, when it has one — is transparent, so the rangefinders see obstacles and never the
  robot, whatever the file gave its geoms. Robot collision geoms collide with obstacles and the
  floor, not with each other; an MJCF's visual geoms (contype and conaffinity 0) collide with
  nothing.
* Skin: one site per cell and ray on the cell's link, z axis along the ray, and one
  ``rangefinder`` per site with the cell's range as cutoff (computed by MuJoCo in each step: 45 µs
  a step for 320 rays). :class:`lexstack.runtime.skin_rays.SkinRays` casts the same rays on
  demand, skipping the robot by geom group — what ``lexstack.mujoco`` uses in a model lexstack did
  not build, and what the video draws.
* Velocity mode: one ``intvelocity`` actuator per joint — the control is the joint
  velocity command, integrated into a position target tracked by a stiff servo —
  and gravity compensation on every robot body (an ideal velocity-controlled arm
  such as the UR5's speedj interface).
* Torque mode: one ``motor`` per joint, bounded by the model's effort limits; a free
  joint for a floating base; box soles matching each contact's corner points, and for a
  point contact a ball of its ``radius`` centred on its frame (the foot meshes do not
  touch the floor); a floor plane. Soles slip at each contact's
  ``mu`` (or the scenario's ``floor: {friction}``), so the controller's friction cone
  is the simulated one.
* Obstacles: boxes, spheres and capsules; those with a path are mocap bodies moved
  by linear interpolation every physics step. A ``crossings`` hand with ``halt`` > 0 is
  cautious: it follows its schedule at most at its fastest speed and waits rather than
  come nearer than ``halt`` to the robot (a person does not push into a robot).
* Lights (rendering only: ``--viewer``, ``--video``): a brighter headlight and two
  directional lights from above, no shadows; no light changes the physics or the rangefinders.

Conversions to pinocchio's convention (q: base xyz + quaternion xyzw + joints; v:
base linear and angular velocity in the base frame + joints) are in :meth:`World.state`.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from lexstack.compiler.mjcf import mjcf_spec
from lexstack.compiler.robots import RobotModel, package_dirs
from lexstack.compiler.stack import CompiledStack
from lexstack.dsl import scenario as SC
from lexstack.dsl.errors import LexstackError
from lexstack.runtime.embedding import JointMap
from lexstack.runtime.skin_rays import SkinRays

log = logging.getLogger("lexstack.runtime")


class WorldError(LexstackError, RuntimeError):
    """The MuJoCo scene cannot be built for this robot and scenario."""

ROBOT_CONTYPE, ROBOT_CONAFFINITY = 1, 0
WORLD_CONTYPE, WORLD_CONAFFINITY = 0, 1
SOLE_THICKNESS = 0.01  # m
#: the runs' robot–obstacle clearance is measured up to this distance [m] (summary: clearance_cap_m)
CLEARANCE_CUTOFF = 0.2
#: stiff floor contacts (time constant 4 ms, critically damped): the thesis' simulator has rigid
#: contacts, and soft ones let a sole pivot before its centre of pressure reaches the edge
FLOOR_SOLREF = (0.004, 1.0)
FLOOR_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)


def _urdf_for_mujoco(robot: RobotModel) -> str:
    root = ET.parse(str(robot.urdf_path)).getroot()
    for link in root.iter("link"):
        for vis in list(link.findall("visual")):
            link.remove(vis)
    share = package_dirs()[0]
    base = robot.urdf_path.parent
    for m in root.iter("mesh"):
        fn = m.get("filename", "")
        if fn.startswith("package://"):
            m.set("filename", f"{share}/{fn[len('package://'):]}")
        elif not fn.startswith("/"):
            m.set("filename", str((base / fn).resolve()))
    repaired = _repair_inertias(root)
    if repaired:
        log.warning("robot '%s': %d link(s) with inertias MuJoCo refuses (%s) get the nearest it takes in the "
                    "simulator: entries below 1e-15 (round-off) set to 0, and a massless link's (≤ %g kg) zero or "
                    "negative principal moments raised", robot.name, len(repaired),
                    ", ".join(repaired[:4]) + (", ..." if len(repaired) > 4 else ""), DECORATION_MASS)
    for old in root.findall("mujoco"):
        root.remove(old)
    mj = ET.SubElement(root, "mujoco")
    # inertiafromgeom false: a link without <inertial> weighs nothing, as pinocchio reads it (MuJoCo's
    # default would give it the mass of its collision geoms, a model the controller does not have)
    ET.SubElement(mj, "compiler", {"strippath": "false", "fusestatic": "false", "discardvisual": "true",
                                   "balanceinertia": "true", "angle": "radian", "inertiafromgeom": "false"})
    return ET.tostring(root, encoding="unicode")


#: a link this light [kg] is a decoration (an antenna, a cover): an inertia MuJoCo refuses is repaired
DECORATION_MASS = 1e-3
#: the smallest principal moment a repaired inertia gets [kg m²]
INERTIA_FLOOR = 1e-12
#: MuJoCo's mjMINVAL: entries below it are zero to MuJoCo
MUJOCO_MINVAL = 1e-15
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def _repair_inertias(root: ET.Element) -> list[str]:
    """Give every URDF link whose rotational inertia has a negative or zero principal moment (MuJoCo
    refuses it: "inertia must have positive eigenvalues") the nearest one that has none (the moments'
    magnitudes, at least INERTIA_FLOOR) when the link is a decoration or a stand-in (mass ≤
    DECORATION_MASS, as the 1e-6 kg bases of quadrupeds whose mass sits on a fixed child: what it
    weighs cannot matter); a heavier one is a WorldError naming the link, except an all-zero tensor
    (a point mass, which MuJoCo takes). Entries below MuJoCo's precision are zeroed first (round-off).
    Returns the repaired links."""
    repaired = []
    moved_by = {j.find("child").get("link"): j.get("name") for j in root.iter("joint")
                if j.get("type") not in ("fixed", None) and j.find("child") is not None}
    for link in root.iter("link"):
        element = link.find("inertial/inertia")
        mass_el = link.find("inertial/mass")
        if element is None or mass_el is None:
            continue
        try:
            v = {k: float(element.get(k, "0")) for k in _INERTIA_KEYS}
            mass = float(mass_el.get("value", "0"))
        except ValueError:
            continue
        inertia = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]],
                            [v["ixz"], v["iyz"], v["izz"]]])
        if not np.isfinite(inertia).all():
            continue
        name = link.get("name", "?")
        noise = (np.abs(inertia) < MUJOCO_MINVAL) & (inertia != 0)
        if noise.any():
            # round-off (icub's 1.4e-20 off the diagonal of a zero tensor): zero to MuJoCo's precision
            inertia[noise] = 0.0
            _write_inertia(element, inertia)
            repaired.append(name)
        if not inertia.any():
            if name in moved_by and mass > 0:
                raise WorldError(f"link '{name}' ({mass:g} kg) moves on joint '{moved_by[name]}' with no rotational "
                                 f"inertia: MuJoCo cannot simulate a moving point mass — give it an inertia in the "
                                 f"robot file")
            continue                             # a fixed point mass: MuJoCo takes an all-zero tensor as it is
        moments, axes = np.linalg.eigh(inertia)
        if moments.min() >= INERTIA_FLOOR:
            continue
        if mass > DECORATION_MASS:
            principal = ", ".join(f"{x:.3g}" for x in moments)
            raise WorldError(f"link '{name}' ({mass:g} kg) has a rotational inertia with a zero or negative principal "
                             f"moment ({principal} kg m²): MuJoCo cannot simulate it, and what it should be is not "
                             f"lexstack's to guess — give it a physical inertia in the robot file")
        _write_inertia(element, axes @ np.diag(np.maximum(np.abs(moments), INERTIA_FLOOR)) @ axes.T)
        if name not in repaired:
            repaired.append(name)
    return repaired


def _write_inertia(element: ET.Element, inertia: np.ndarray) -> None:
    for key, (i, j) in zip(_INERTIA_KEYS, ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))):
        element.set(key, repr(float(inertia[i, j])))


#: mesh formats MuJoCo reads itself; others are replaced by their vertices (MuJoCo collides with the convex hull)
MUJOCO_MESH_FORMATS = (".stl", ".obj", ".msh")


def _ascii_stl(path: str) -> bool:
    """Whether a mesh file is an ASCII STL (MuJoCo decodes binary STL only)."""
    if not path.lower().endswith(".stl"):
        return False
    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError:
        return False
    return head.lstrip().startswith(b"solid") and b"facet" in head


def _replace_undecodable_meshes(spec: "mujoco.MjSpec", robot: RobotModel) -> list[str]:
    """Give every mesh MuJoCo cannot decode (COLLADA ``.dae`` and the like) the vertices pinocchio's
    mesh loader reads from it; returns the replaced files. Collisions in MuJoCo use a mesh's
    convex hull in any case, so this changes no contact."""
    todo = [m for m in spec.meshes if m.file and (not m.file.lower().endswith(MUJOCO_MESH_FORMATS)
                                                  or _ascii_stl(m.file))]
    if not todo:
        return []
    vertices = robot.collision_mesh_vertices()
    done = []
    for m in todo:
        verts = vertices.get(str(Path(m.file).resolve()))
        if verts is None or not len(verts):
            raise WorldError(f"collision mesh {m.file} of robot '{robot.name}' cannot be read: MuJoCo has no "
                             f"decoder for '{Path(m.file).suffix}' and pinocchio did not load it")
        m.file = ""
        m.uservert = np.ascontiguousarray(verts, dtype=float).ravel()
        done.append(Path(m.name).name)
    return done


#: velocity servo stiffness [N m/rad], and the largest ω·dt (ω = sqrt(kp / I)) it may reach
SERVO_KP, SERVO_MAX_OMEGA_DT = 5000.0, 1.2


def servo_stiffness(robot: RobotModel, timestep: float) -> np.ndarray:
    """Per actuated joint the velocity servo's stiffness [N m/rad]: SERVO_KP, lowered on joints so
    light that it would be unstable at the physics step (ω·dt > 1.2 with the joint's inertia,
    armature included, in the robot's neutral pose — MuJoCo's initial one). The UR5 and Panda keep
    5000 on every joint; a Kinova wrist gets ~300."""
    import pinocchio as pin
    data = robot.model.createData()
    M = pin.crba(robot.model, data, robot.neutral())
    inertia = np.diag(M)[robot.base_nv:] + 0.0
    return np.minimum(SERVO_KP, (SERVO_MAX_OMEGA_DT / timestep) ** 2 * inertia)


def check_robot_scene(robot: RobotModel) -> None:
    """Raise WorldError (naming what) when MuJoCo cannot simulate the robot file: the robot alone
    as the simulation loads it, compiled."""
    spec = _robot_spec(robot)
    _replace_undecodable_meshes(spec, robot)
    try:
        spec.compile()
    except ValueError as exc:
        raise WorldError(f"MuJoCo cannot load robot '{robot.name}': {' '.join(str(exc).split())}") from None


def _robot_spec(robot: RobotModel) -> "mujoco.MjSpec":
    """The robot alone as an MjSpec: the URDF prepared for MuJoCo, or the MJCF as it is without its
    actuators and sensors (the world adds its own)."""
    if robot.format == "urdf":
        spec = mujoco.MjSpec.from_string(_urdf_for_mujoco(robot))
        for mesh in spec.meshes:
            # the links' inertias are the file's (inertiafromgeom false): a mesh's own is never used,
            # and the shell's is defined for any mesh (a flat one has no volume to take it from)
            mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
        return spec
    spec = mjcf_spec(robot.path)
    _reset_options(spec, robot.name)
    dropped = [a.name for a in spec.actuators] + [s.name for s in spec.sensors]
    for element in list(spec.actuators) + list(spec.sensors):
        spec.delete(element)
    if dropped:
        log.warning("robot '%s': the MJCF's own actuators and sensors (%s) are replaced by lexstack's", robot.name,
                    ", ".join(n or "unnamed" for n in dropped[:4]) + (", ..." if len(dropped) > 4 else ""))
    return spec


def _quat_z_to(d: np.ndarray) -> list[float]:
    """Quaternion (w, x, y, z) rotating the z axis onto unit vector d."""
    z = np.array([0.0, 0.0, 1.0])
    d = d / np.linalg.norm(d)
    c = float(np.dot(z, d))
    if c > 1 - 1e-12:
        return [1.0, 0.0, 0.0, 0.0]
    if c < -1 + 1e-12:
        return [0.0, 1.0, 0.0, 0.0]
    axis = np.cross(z, d)
    axis /= np.linalg.norm(axis)
    ang = math.acos(c)
    return [math.cos(ang / 2), *(math.sin(ang / 2) * axis)]


def _rpy_quat(rpy) -> list[float]:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (math.cos(r / 2), math.sin(r / 2), math.cos(p / 2), math.sin(p / 2),
                              math.cos(y / 2), math.sin(y / 2))
    return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy]


@dataclass
class MovingObstacle:
    """A mocap obstacle on a timed path. A cautious one (``halt`` > 0, a person's hand) moves towards
    its scheduled position at most at ``max_speed`` [m/s] and never nearer than ``halt`` [m] to the
    robot: it waits where it is rather than push into the robot, and catches up once it may."""

    mocap: int
    times: np.ndarray
    points: np.ndarray
    geom: int = -1
    halt: float = 0.0
    max_speed: float = math.inf

    def position(self, t: float) -> np.ndarray:
        return np.array([np.interp(t, self.times, self.points[:, k]) for k in range(3)])


@dataclass
class World:
    """A compiled MuJoCo scene and the maps between it and the controller's conventions."""

    model: mujoco.MjModel
    data: mujoco.MjData
    joints: JointMap
    actuators: np.ndarray
    robot_geoms: np.ndarray
    obstacle_geoms: np.ndarray
    sole_geoms: np.ndarray
    floor_geom: int
    skin: SkinRays
    moving: list[MovingObstacle] = field(default_factory=list)
    control_substeps: int = 1
    mode: str = "velocity"
    #: per skin group, per cell, the sensordata addresses of its rays' rangefinders
    rangefinders: dict = field(default_factory=dict)
    _skin_index: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        # per pair of geom ids: is a contact between them the floor touching something not a sole
        # (the fall test, every tick)
        not_sole = np.ones(self.model.ngeom, dtype=bool)
        not_sole[self.sole_geoms] = False
        self._floor_touch = np.zeros((self.model.ngeom, self.model.ngeom), dtype=bool)
        if self.floor_geom >= 0:
            self._floor_touch[self.floor_geom, :] = not_sole
            self._floor_touch[:, self.floor_geom] |= not_sole

    @property
    def floating(self) -> bool:
        return self.joints.floating

    @property
    def flat_soles(self) -> np.ndarray:
        """The sole geoms that are boxes (not the balls of point contacts)."""
        return self.sole_geoms[self.model.geom_type[self.sole_geoms] == int(mujoco.mjtGeom.mjGEOM_BOX)]

    def lowest_sole_point(self) -> float | None:
        """Height of the lowest point of any sole or foot ball [m] in the current state (after
        ``set_state``), None without soles."""
        g = self.sole_geoms
        if not g.size:
            return None
        m, d = self.model, self.data
        R = d.geom_xmat[g].reshape(-1, 3, 3)
        box = m.geom_type[g] == int(mujoco.mjtGeom.mjGEOM_BOX)
        # a box's lowest corner: centre z − Σ_k |R[2, k]| half_k; a ball's: centre z − radius
        depth = np.where(box, np.einsum("sk,sk->s", np.abs(R[:, 2, :]), m.geom_size[g]), m.geom_size[g][:, 0])
        return float((d.geom_xpos[g][:, 2] - depth).min())

    @property
    def qpos_adr(self) -> np.ndarray:
        """Per actuated joint (pinocchio order) its address in qpos."""
        return self.joints.qpos_adr

    def fresh(self) -> "World":
        """This world with new simulation data, in MuJoCo's initial state, and the same compiled
        model: what the next trial of a sweep runs in, without compiling the scene again."""
        return dataclasses.replace(self, data=mujoco.MjData(self.model))

    # -- state -------------------------------------------------------------------------
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) in pinocchio's convention."""
        return self.joints.state(self.data)

    def set_state(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Put the simulator in configuration q (pinocchio convention), velocity v (default 0)."""
        d = self.data
        d.qvel[:] = 0.0
        self.joints.set_state(d, q, v)
        if self.mode == "velocity" and self.model.na:
            d.act[:] = d.qpos[self.joints.qpos_adr]
        mujoco.mj_forward(self.model, d)

    # -- sensors -----------------------------------------------------------------------
    def read_skin(self, group: str) -> np.ndarray:
        """Raw distances per cell [m]: the minimum over the cell's rays; -1 when no ray hits. Read from
        the rangefinders MuJoCo computed in the last step (the robot's geoms are transparent and have
        no material: the rays skip them); :attr:`skin` casts the same rays on demand."""
        idx = self._skin_index.get(group)
        if idx is None:
            rays = self.rangefinders[group]
            width = max(len(r) for r in rays) if rays else 1
            idx = np.array([r + [r[0]] * (width - len(r)) for r in rays], dtype=int).reshape(len(rays), width)
            self._skin_index[group] = idx
        vals = self.data.sensordata[idx]
        best = np.where(vals >= 0, vals, np.inf).min(axis=1)
        return np.where(np.isfinite(best), best, -1.0)

    def robot_obstacle_contacts(self) -> int:
        """Number of active contacts between robot geoms and obstacles."""
        d = self.data
        if not self.obstacle_geoms.size or d.ncon == 0:
            return 0
        g1 = d.contact.geom1[: d.ncon]
        g2 = d.contact.geom2[: d.ncon]
        rob = np.isin(g1, self.robot_geoms) & np.isin(g2, self.obstacle_geoms) | \
            np.isin(g2, self.robot_geoms) & np.isin(g1, self.obstacle_geoms)
        return int(np.count_nonzero(rob & (d.contact.dist[: d.ncon] <= 0)))

    def non_sole_floor_contacts(self) -> int:
        """Contacts between the floor and any geom that is not a sole."""
        d = self.data
        if self.floor_geom < 0 or d.ncon == 0:
            return 0
        g = d.contact.geom[: d.ncon]
        return int(np.count_nonzero(self._floor_touch[g[:, 0], g[:, 1]]))

    def clearance(self, cutoff: float = 0.2) -> float:
        """True minimum distance between the robot and the obstacles [m], measured up to ``cutoff``
        (a value of ``cutoff`` means at least that far)."""
        return min((self._gap(int(o), cutoff) for o in self.obstacle_geoms), default=cutoff)

    def _move_cautiously(self, mo: MovingObstacle, t: float, dt: float) -> None:
        """One physics step of a cautious obstacle (see :class:`MovingObstacle`)."""
        m, d = self.model, self.data
        here = d.mocap_pos[mo.mocap].copy()
        step = mo.position(t) - here
        length = float(np.linalg.norm(step))
        if length < 1e-12:
            return
        if length > mo.max_speed * dt:
            step *= mo.max_speed * dt / length
        before = self._gap(mo.geom, mo.halt + 0.05)
        d.mocap_pos[mo.mocap] = here + step
        mujoco.mj_kinematics(m, d)
        after = self._gap(mo.geom, mo.halt + 0.05)
        if after < mo.halt and after < before:
            d.mocap_pos[mo.mocap] = here          # it would come nearer than halt: wait
            mujoco.mj_kinematics(m, d)

    def _gap(self, geom: int, cutoff: float) -> float:
        """Distance from one geom to the robot [m] (≤ cutoff)."""
        best = cutoff
        for g in self.robot_geoms:
            best = min(best, mujoco.mj_geomDistance(self.model, self.data, int(g), geom, cutoff, None))
        return best

    # -- acting ----------------------------------------------------------------------------
    def apply(self, command: np.ndarray) -> None:
        """Velocity mode: joint velocity command [rad/s]; torque mode: joint torques [N m]."""
        self.data.ctrl[self.actuators] = command

    def step(self, t: float, pushes: tuple = ()) -> None:
        """One control period: ``control_substeps`` physics steps starting at time t."""
        m, d = self.model, self.data
        dt = m.opt.timestep
        for k in range(self.control_substeps):
            tk = t + k * dt
            for mo in self.moving:
                if mo.halt > 0:
                    self._move_cautiously(mo, tk, dt)
                else:
                    d.mocap_pos[mo.mocap] = mo.position(tk)
            if pushes:
                d.xfrc_applied[:] = 0.0
                for body, force, start, duration in pushes:
                    if start <= tk < start + duration:
                        d.xfrc_applied[body, :3] = force
            mujoco.mj_step(m, d)


@dataclass
class SceneSpec:
    """The scene before MuJoCo compiles it: the MjSpec and the names the World looks up after."""

    spec: "mujoco.MjSpec"
    robot_bodies: list[str]
    sole_names: list[str]
    has_floor: bool
    moving: list
    #: per skin group, per cell, the rangefinder sensor names of its rays
    sensors: dict


def scene_spec(robot: RobotModel, compiled: CompiledStack, scenario: SC.Scenario | None,
               physics_dt: float | None = None) -> SceneSpec:
    """The MuJoCo scene for a compiled stack and a scenario, not yet compiled (see the module docstring)."""
    torque = compiled.mode == "torque"
    spec = _robot_spec(robot)
    replaced = _replace_undecodable_meshes(spec, robot)
    if replaced:
        log.warning("robot '%s': %d collision mesh(es) MuJoCo cannot decode (%s) are used as the convex hulls of "
                    "their vertices", robot.name, len(replaced),
                    ", ".join(replaced[:4]) + (", ..." if len(replaced) > 4 else ""))
    _set_options(spec, physics_dt or (compiled.dt if torque else 0.002), torque)
    robot_bodies = _prepare_robot(spec, robot, torque)
    floor = scenario.floor.friction if scenario is not None else None
    sole_names = _add_soles(spec, compiled, floor) if torque else []
    has_floor = robot.floating and _add_floor(spec, floor if floor is not None else _softest_sole(compiled))
    sensors = _add_skin(spec, compiled)
    moving_specs = _add_obstacles(spec, scenario)
    _add_actuators(spec, robot, torque, spec.option.timestep)
    _add_lights(spec)
    return SceneSpec(spec, [b.name for b in robot_bodies], sole_names, has_floor, moving_specs, sensors)


def build_world(robot: RobotModel, compiled: CompiledStack, scenario: SC.Scenario | None,
                physics_dt: float | None = None) -> World:
    """Assemble and compile the MuJoCo scene for a compiled stack and a scenario (see the module docstring)."""
    scene = scene_spec(robot, compiled, scenario, physics_dt)
    try:
        model = scene.spec.compile()
    except ValueError as exc:
        raise WorldError(f"MuJoCo cannot build the scene for robot '{robot.name}': {exc}") from None
    return _index(model, mujoco.MjData(model), robot, compiled, scene)


#: what an MJCF's <option> may set that lexstack's simulation takes MuJoCo's defaults for instead
_OPTION_FIELDS = ("gravity", "wind", "magnetic", "density", "viscosity", "o_margin", "o_solref", "o_solimp",
                  "o_friction", "impratio", "tolerance", "ls_tolerance", "noslip_tolerance", "ccd_tolerance",
                  "iterations", "ls_iterations", "noslip_iterations", "ccd_iterations", "disableflags",
                  "enableflags", "disableactuator", "sdf_initpoints", "sdf_iterations", "cone", "jacobian", "solver")


def _reset_options(spec: "mujoco.MjSpec", robot_name: str) -> list[str]:
    """Put the options an MJCF robot file sets back to MuJoCo's defaults (the controller's model has
    none of them; contact flags such as ``nativeccd="disable"`` would change contact physics under it),
    with a warning naming them. Returns what the file set, as the warning words it."""
    default = mujoco.MjSpec().option
    changed = []
    for name in _OPTION_FIELDS:
        if not hasattr(default, name):
            continue
        ours, theirs = getattr(default, name), getattr(spec.option, name)
        if not np.array_equal(np.asarray(ours), np.asarray(theirs)):
            bits = {"disableflags": mujoco.mjtDisableBit, "enableflags": mujoco.mjtEnableBit}.get(name)
            if bits is None:
                changed.append(f"{name}={np.round(np.asarray(theirs, dtype=float), 6).tolist()}")
            else:
                flips = [key.split("_", 1)[1].lower() for key, bit in bits.__members__.items()
                         if "_" in key and (int(ours) ^ int(theirs)) & int(bit)]
                verb = "disables" if name == "disableflags" else "enables"
                changed.append(f"{verb} {', '.join(flips)}")
            setattr(spec.option, name, ours)
    if changed:
        log.warning("robot '%s': the MJCF's <option> %s; lexstack's simulation uses MuJoCo's defaults instead "
                    "(the controller's model has none of them)", robot_name, "; ".join(changed))
    return changed


def _set_options(spec: "mujoco.MjSpec", timestep: float, torque: bool) -> None:
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if torque else mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.visual.global_.offwidth = 960
    spec.visual.global_.offheight = 720


def _prepare_robot(spec: "mujoco.MjSpec", robot: RobotModel, torque: bool) -> list:
    """The simulator plays the nominal rigid-body model: no joint damping or dry friction from the
    robot file (the controller's pinocchio model has none either), the motor rotors' armature as in
    pinocchio, transparent collision geoms that touch obstacles and the floor, gravity compensation
    in velocity mode, a free joint for a floating base. Returns the robot's bodies."""
    robot_bodies = [b for b in spec.bodies if b.name not in ("world", "")]
    armature = dict(zip(robot.joints, robot.armature()))
    for j in spec.joints:
        j.damping = np.zeros(len(np.atleast_1d(j.damping)))
        j.frictionloss = 0.0
        j.armature = float(armature.get(j.name, 0.0))
    for b in robot_bodies:
        for g in b.geoms:
            colliding = robot.format == "urdf" or bool(g.contype or g.conaffinity)
            # transparent, and without the material whose colour MuJoCo's rays would take instead:
            # the rangefinders skip every robot geom
            g.material = ""
            g.rgba = [0.7, 0.7, 0.75, 0.0]
            g.contype, g.conaffinity = (ROBOT_CONTYPE, ROBOT_CONAFFINITY) if colliding else (0, 0)
            g.group = 3
        if not torque:
            b.gravcomp = 1.0
    if robot.floating:
        root = [b for b in spec.worldbody.bodies][0]
        root.add_freejoint(name="root")
    return robot_bodies


#: MuJoCo's torsional and rolling friction of the soles and the floor
SPIN_ROLL_FRICTION = (0.005, 0.0001)


def _softest_sole(compiled: CompiledStack) -> float:
    """The smallest contact ``mu`` of the spec (1.0 without contacts)."""
    return min((c.mu for c in compiled.contacts.values()), default=1.0)


def _add_soles(spec: "mujoco.MjSpec", compiled: CompiledStack, floor_friction: float | None) -> list[str]:
    """A box sole per contact matching its corner points, a ball for a point contact (the foot meshes
    stop touching). MuJoCo
    takes the larger friction of two touching geoms: each sole gets its contact's ``mu`` (or the
    scenario's floor friction) and the floor the smallest of them, so a sole slips on the floor
    at the friction its controller assumes."""
    names = []
    for name, c in compiled.contacts.items():
        body = spec.body(c.frame)
        corners = np.asarray(c.corners)
        lo, hi = corners.min(0), corners.max(0)
        for b in (body, body.parent):
            if b is not None:
                for g in b.geoms:
                    g.contype = 0
        friction = [floor_friction if floor_friction is not None else c.mu, *SPIN_ROLL_FRICTION]
        if c.point:
            # a point contact: a ball centred on the frame origin (the controller's contact point)
            g = body.add_geom(name=f"sole_{name}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[float(c.radius), 0, 0],
                              pos=[0.0, 0.0, 0.0], rgba=[0.3, 0.3, 0.3, 0.0], contype=ROBOT_CONTYPE,
                              conaffinity=ROBOT_CONAFFINITY, friction=friction, mass=0.0)
        else:
            g = body.add_geom(name=f"sole_{name}", type=mujoco.mjtGeom.mjGEOM_BOX,
                              size=[(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, SOLE_THICKNESS / 2],
                              pos=[(hi[0] + lo[0]) / 2, (hi[1] + lo[1]) / 2, lo[2] + SOLE_THICKNESS / 2],
                              rgba=[0.3, 0.3, 0.3, 0.0], contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY,
                              friction=friction, mass=0.0)
        g.group = 3
        names.append(g.name)
    return names


def _add_floor(spec: "mujoco.MjSpec", friction: float) -> bool:
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1], rgba=[0.8, 0.8, 0.8, 1],
                            contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY,
                            friction=[friction, *SPIN_ROLL_FRICTION],
                            solref=list(FLOOR_SOLREF), solimp=list(FLOOR_SOLIMP))
    return True


def _add_skin(spec: "mujoco.MjSpec", compiled: CompiledStack) -> dict[str, list[list[str]]]:
    """One site per skin cell and ray (z along the ray, site group 4) and one ``rangefinder`` on it with
    the cell's range as cutoff; returns the sensor names per group and cell."""
    names: dict[str, list[list[str]]] = {}
    for group, cells in compiled.cells.items():
        names[group] = []
        for cell in cells:
            body = spec.body(cell.link)
            rays = []
            for r, direction in enumerate(cell.ray_directions()):
                name = f"skin_{group}_{cell.index}_{r}"
                body.add_site(name=name, pos=list(cell.position), quat=_quat_z_to(np.asarray(direction)),
                              size=[0.004, 0.004, 0.004], rgba=[1, 0.2, 0.2, 1], group=4)
                spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_RANGEFINDER, objtype=mujoco.mjtObj.mjOBJ_SITE,
                                objname=name, cutoff=cell.range, intprm=[1, 0, 0])  # data: the distance only
                rays.append(name)
            names[group].append(rays)
    return names


def _add_obstacles(spec: "mujoco.MjSpec", scenario: SC.Scenario | None) -> list:
    """The scenario's obstacles; those with a path become mocap bodies. Returns (body, obstacle) of those."""
    moving = []
    for ob in scenario.obstacles if scenario is not None else ():
        kind = (mujoco.mjtGeom.mjGEOM_BOX if isinstance(ob, SC.Box) else
                mujoco.mjtGeom.mjGEOM_SPHERE if isinstance(ob, SC.Sphere) else mujoco.mjtGeom.mjGEOM_CAPSULE)
        if isinstance(ob, SC.Box):
            size = [s / 2 for s in ob.size]
        elif isinstance(ob, SC.Sphere):
            size = [ob.radius, 0, 0]
        else:
            size = [ob.radius, ob.length / 2, 0]
        if ob.path:
            body = spec.worldbody.add_body(name=f"obstacle_{ob.name}", mocap=True, pos=list(ob.path[0].position),
                                           quat=_rpy_quat(ob.rpy))
            moving.append((body.name, ob))
            parent, pos, quat = body, [0, 0, 0], [1, 0, 0, 0]
        else:
            parent, pos, quat = spec.worldbody, list(ob.position), _rpy_quat(ob.rpy)
        parent.add_geom(name=f"obstacle_{ob.name}", type=kind, size=size, pos=pos, quat=quat,
                        rgba=[0.85, 0.55, 0.2, 1.0], contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY)
    return moving


def _add_lights(spec: "mujoco.MjSpec") -> None:
    """Rendering only: a brighter headlight and two directional lights from above (a key light and a
    fill light from the other side), casting no shadows (software OpenGL renders a shadowed frame 10x
    slower). Lights take no part in the physics or the ray casts."""
    head = spec.visual.headlight
    head.ambient, head.diffuse, head.specular = [0.25] * 3, [0.45] * 3, [0.1] * 3
    for name, direction, diffuse in (("key_light", [0.4, 0.3, -1.0], 0.55), ("fill_light", [-0.5, -0.4, -0.8], 0.25)):
        spec.worldbody.add_light(name=name, type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, pos=[0, 0, 4],
                                 dir=direction, diffuse=[diffuse] * 3, specular=[0.1] * 3, castshadow=False)


def _add_actuators(spec: "mujoco.MjSpec", robot: RobotModel, torque: bool, timestep: float) -> None:
    """Torque mode: a motor per joint within the effort limits. Velocity mode: an integrated-velocity
    servo per joint (the command is the joint velocity, bounded by the velocity limits)."""
    limits_lo, limits_hi = robot.position_limits()
    vmax = robot.velocity_limits()
    effort = robot.effort_limits()
    kp = servo_stiffness(robot, timestep)
    for i, jname in enumerate(robot.joints):
        a = spec.add_actuator(name=f"act_{jname}", target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        # a limit the file does not give (inf, or 0: see compiler.robots.robot_file_problems) bounds nothing
        if torque:
            a.set_to_motor()
            _bound(a, "ctrl", effort[i])
        else:
            a.set_to_intvelocity(kp=float(kp[i]), dampratio=1.0)
            _bound(a, "ctrl", vmax[i])
            if np.isfinite(limits_lo[i]) and np.isfinite(limits_hi[i]) and limits_lo[i] < limits_hi[i]:
                a.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE
                a.actrange = [limits_lo[i], limits_hi[i]]
            else:
                a.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE


def _bound(actuator, what: str, limit: float) -> None:
    """±limit on an actuator's control (``what`` "ctrl"), or none for a limit that is not positive
    and finite."""
    if np.isfinite(limit) and limit > 0:
        setattr(actuator, f"{what}limited", mujoco.mjtLimited.mjLIMITED_TRUE)
        setattr(actuator, f"{what}range", [-limit, limit])
    else:
        setattr(actuator, f"{what}limited", mujoco.mjtLimited.mjLIMITED_FALSE)


def _index(model, data, robot: RobotModel, compiled: CompiledStack, scene: SceneSpec) -> World:
    """The World: the compiled model and every address the loop reads each tick."""
    name2id = mujoco.mj_name2id
    joints = JointMap.find(model, robot)
    actuators = np.array([name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"act_{j}") for j in robot.joints])
    robot_body_ids = {name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in scene.robot_bodies}
    robot_geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in robot_body_ids
                            and model.geom_contype[g]], dtype=int)
    obstacle_geoms = np.array([g for g in range(model.ngeom) if (model.geom(g).name or "").startswith("obstacle_")],
                              dtype=int)
    sole_geoms = np.array([name2id(model, mujoco.mjtObj.mjOBJ_GEOM, s) for s in scene.sole_names], dtype=int)
    skin = SkinRays(model, compiled.cells, robot_body_ids)
    ranges = {g: [[int(model.sensor_adr[name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, s)]) for s in rays]
                  for rays in cells] for g, cells in scene.sensors.items()}
    moving = []
    for bname, ob in scene.moving:
        bid = name2id(model, mujoco.mjtObj.mjOBJ_BODY, bname)
        cautious = isinstance(ob, SC.Crossings) and ob.halt > 0
        moving.append(MovingObstacle(int(model.body_mocapid[bid]), np.array([p.time for p in ob.path]),
                                     np.array([p.position for p in ob.path]),
                                     geom=name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle_{ob.name}"),
                                     halt=ob.halt if cautious else 0.0,
                                     max_speed=ob.speed_max if cautious else math.inf))
    substeps = max(1, int(round(compiled.dt / model.opt.timestep)))
    floor = name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor") if scene.has_floor else -1
    return World(model, data, joints, actuators, robot_geoms, obstacle_geoms, sole_geoms, floor, skin, moving,
                 substeps, compiled.mode, ranges)
