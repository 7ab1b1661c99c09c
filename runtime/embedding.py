"""A compiled stack in a MuJoCo model someone else owns (public as :mod:`lexstack.mujoco`).

:func:`attach` binds a :class:`~lexstack.runtime.controller.Controller` to a compiled
``mujoco.MjModel`` that contains the controller's robot — lexstack's own scene
(:func:`scene`) or any model with the robot's joints and bodies under the same names — and
gives what a tick needs from a ``mujoco.MjData``: the state in the controller's convention,
the skin's readings, and the command written to the actuators. No naming convention is
assumed: joints are found by name, actuators by the joint they drive.

Conventions (as :class:`~lexstack.runtime.controller.RobotState`): q and v in pinocchio's
order; for a floating base q = (base xyz [m], quaternion x y z w, joints), v = (base linear
velocity [m/s] and angular velocity [rad/s] in the base frame, joints). MuJoCo keeps the base
quaternion as w x y z and its linear velocity in the world frame; continuous joints are one
angle in MuJoCo and (cos, sin) in pinocchio.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from lexstack.compiler.robots import RobotModel
from lexstack.dsl.errors import LexstackError
from lexstack.runtime.skin_rays import SkinRays


class AttachError(LexstackError, ValueError):
    """The MuJoCo model does not hold the controller's robot as the controller needs it."""


@dataclass
class JointMap:
    """Where a robot's joints are in a MuJoCo model: per actuated joint (pinocchio order) its
    qpos and dof address, and for a floating base the free joint's qpos and dof address."""

    robot: RobotModel
    qpos_adr: np.ndarray
    dof_adr: np.ndarray
    base_qpos: int = -1
    base_dof: int = -1

    def __post_init__(self) -> None:
        self.floating = self.base_qpos >= 0
        b, d = self.base_qpos, self.base_dof
        # pinocchio's base quaternion is (x, y, z, w), MuJoCo's (w, x, y, z)
        self._q_index = np.r_[b, b + 1, b + 2, b + 4, b + 5, b + 6, b + 3, self.qpos_adr].astype(np.intp)
        self._v_index = np.r_[d:d + 6, self.dof_adr].astype(np.intp)
        self._continuous = bool(self.robot.continuous.any())
        self._R = np.empty(9)

    @classmethod
    def find(cls, model: "mujoco.MjModel", robot: RobotModel) -> "JointMap":
        """The robot's joints in ``model``, by name; a floating base's free joint on the body of the
        robot's root link (or the model's only free joint)."""
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in robot.joints]
        missing = [j for j, i in zip(robot.joints, jid) if i < 0]
        if missing:
            raise AttachError(f"the MuJoCo model has no joint named {', '.join(missing[:5])}"
                              f"{' ...' if len(missing) > 5 else ''} (robot '{robot.name}' has {robot.n_actuated} "
                              f"joints: {', '.join(robot.joints[:8])}{' ...' if robot.n_actuated > 8 else ''})")
        kinds = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
        wrong = [j for j, i in zip(robot.joints, jid) if int(model.jnt_type[i]) not in kinds]
        if wrong:
            raise AttachError(f"joints {', '.join(wrong)} are not hinge or slide joints in the MuJoCo model")
        base_qpos = base_dof = -1
        if robot.floating:
            free = [j for j in range(model.njnt) if int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]
            root = robot.body_frame_of_joint_child().get(1, "")
            on_root = [j for j in free if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY,
                                                            model.jnt_bodyid[j]) == root]
            chosen = on_root or (free if len(free) == 1 else [])
            if not chosen:
                raise AttachError(f"robot '{robot.name}' has a floating base: the MuJoCo model needs a free joint on "
                                  f"body '{root}' ({len(free)} free joints elsewhere)")
            base_qpos, base_dof = int(model.jnt_qposadr[chosen[0]]), int(model.jnt_dofadr[chosen[0]])
        return cls(robot, np.array([model.jnt_qposadr[i] for i in jid], dtype=int),
                   np.array([model.jnt_dofadr[i] for i in jid], dtype=int), base_qpos, base_dof)

    def state(self, data: "mujoco.MjData") -> tuple[np.ndarray, np.ndarray]:
        """(q, v) in pinocchio's convention from ``data``."""
        if not self.floating:
            qj = data.qpos[self.qpos_adr]
            return (self.robot.configuration(qj) if self._continuous else qj.copy()), data.qvel[self.dof_adr]
        v = data.qvel[self._v_index]
        mujoco.mju_quat2Mat(self._R, data.qpos[self.base_qpos + 3:self.base_qpos + 7])
        v[0:3] = self._R.reshape(3, 3).T.dot(v[0:3])
        if not self._continuous:
            return data.qpos[self._q_index], v
        return self.robot.configuration(data.qpos[self.qpos_adr], data.qpos[self._q_index[:7]]), v

    def set_state(self, data: "mujoco.MjData", q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Write configuration q and velocity v (default 0) in pinocchio's convention into ``data``
        (the robot's entries only: other bodies keep theirs)."""
        q = np.asarray(q, dtype=float)
        data.qpos[self.qpos_adr] = self.robot.joint_positions(q)
        data.qvel[self.dof_adr] = 0.0
        if self.floating:
            b, d = self.base_qpos, self.base_dof
            data.qpos[b:b + 3] = q[0:3]
            data.qpos[b + 3:b + 7] = [q[6], q[3], q[4], q[5]]
            data.qvel[d:d + 6] = 0.0
        if v is None:
            return
        v = np.asarray(v, dtype=float)
        if self.floating:
            R = np.empty(9)
            mujoco.mju_quat2Mat(R, data.qpos[self.base_qpos + 3:self.base_qpos + 7])
            data.qvel[self.base_dof:self.base_dof + 3] = R.reshape(3, 3) @ v[0:3]
            data.qvel[self.base_dof + 3:self.base_dof + 6] = v[3:6]
            data.qvel[self.dof_adr] = v[6:]
        else:
            data.qvel[self.dof_adr] = v


def robot_bodies(model: "mujoco.MjModel", robot: RobotModel) -> set[int]:
    """Ids of the MuJoCo bodies that are the robot's: those named after its links and every body
    below them."""
    named = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link) for link in robot.links}
    named.discard(-1)
    named.discard(0)
    out = set()
    for b in range(1, model.nbody):
        a = b
        while a > 0 and a not in named:
            a = int(model.body_parentid[a])
        if a > 0:
            out.add(b)
    return out


def joint_actuators(model: "mujoco.MjModel", joints: JointMap) -> np.ndarray:
    """Per actuated joint the id of the one actuator that drives it (a joint transmission)."""
    names = joints.robot.joints
    out, problems = [], []
    for name in names:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        found = [a for a in range(model.nu) if int(model.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)
                 and model.actuator_trnid[a, 0] == jid]
        if len(found) != 1:
            problems.append(f"'{name}' ({len(found)})")
        else:
            out.append(found[0])
    if problems:
        raise AttachError(f"each joint needs exactly one actuator driving it; these have another number: "
                          f"{', '.join(problems[:6])}{' ...' if len(problems) > 6 else ''}")
    return np.array(out, dtype=int)


class Attachment:
    """A controller bound to a compiled MuJoCo model (see :func:`attach`).

    * :meth:`state` — the robot's :class:`RobotState` from ``data``; :meth:`set_state` the reverse;
    * :meth:`readings` — per skin group the cells' distances [m], +inf where nothing is in range;
    * :meth:`step` — one tick: state and readings in, ``controller.step``, the command written
      into ``data.ctrl`` (joint velocities [rad/s] in velocity mode, torques [N m] in torque
      mode); returns the :class:`Step`.
    """

    def __init__(self, model: "mujoco.MjModel", controller, actuators: bool = True):
        self.model = model
        self.controller = controller
        robot = controller.robot
        self.joints = JointMap.find(model, robot)
        self.bodies = robot_bodies(model, robot)
        cells = controller.compiled.cells
        missing = sorted({c.link for group in cells.values() for c in group
                          if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, c.link) < 0})
        if missing:
            raise AttachError(f"skin cells sit on links the MuJoCo model has no body for: {', '.join(missing)}")
        self.skin = SkinRays(model, cells, self.bodies)
        #: per actuated joint the actuator driving it (None when attached with ``actuators=False``)
        self.actuators = joint_actuators(model, self.joints) if actuators else None

    def state(self, data: "mujoco.MjData"):
        from lexstack.runtime.controller import RobotState
        q, v = self.joints.state(data)
        return RobotState(q.copy(), v.copy())

    def set_state(self, data: "mujoco.MjData", q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Put the robot in configuration q and velocity v (default 0), pinocchio's convention, and
        the activation of integrated-velocity actuators (``intvelocity``: their position targets)
        at the joints' positions, so that the servos hold the new pose; then ``mj_forward``."""
        self.joints.set_state(data, q, v)
        if self.actuators is not None:
            m, integrator = self.model, int(mujoco.mjtDyn.mjDYN_INTEGRATOR)
            for a, adr in zip(self.actuators, self.joints.qpos_adr):
                if int(m.actuator_dyntype[a]) == integrator and m.actuator_actadr[a] >= 0:
                    data.act[m.actuator_actadr[a]] = data.qpos[adr]
        mujoco.mj_forward(self.model, data)

    def readings(self, data: "mujoco.MjData") -> dict[str, np.ndarray]:
        out = {}
        for group in self.skin.groups:
            raw = self.skin.read(data, group)
            out[group] = np.where(raw >= 0, raw, np.inf)
        return out

    def step(self, data: "mujoco.MjData", references: dict | None = None, time_s: float | None = None):
        step = self.controller.step(self.state(data), self.readings(data), references, time_s=time_s)
        if self.actuators is None:
            raise AttachError("attached with actuators=False: write step.command into data.ctrl yourself")
        data.ctrl[self.actuators] = step.command
        return step


def attach(model: "mujoco.MjModel", controller, actuators: bool = True) -> Attachment:
    """Bind ``controller`` to a compiled MuJoCo ``model`` holding its robot (joints and link bodies
    under the robot file's names, one actuator per joint unless ``actuators`` is False). Raises
    :class:`AttachError` naming what is missing."""
    return Attachment(model, controller, actuators)
