"""lexstack in your own MuJoCo loop: you own the model, the data and ``mj_step``; the controller
owns the tick.

* :func:`scene` — lexstack's scene for a controller as a ``mujoco.MjSpec`` to add your own
  things to and compile yourself: the robot (its collision geoms in geom group 3,
  transparent), one actuator per joint named ``act_<joint>`` (velocity mode: an integrated-
  velocity servo, control = joint velocity [rad/s]; torque mode: a motor, control = torque
  [N m]), a site per skin ray (``skin_<group>_<cell>_<ray>``, site group 4), the scenario's
  obstacles (those with a path are mocap bodies, still unless you move them), and for a
  floating base a free joint ``root``, box soles and a floor.
* :func:`attach` — binds the controller to a compiled model holding its robot (yours, or
  :func:`scene`'s): joints by name, actuators by the joint they drive, the skin's rays cast
  from the cells' links and blind to the robot's own bodies. The :class:`Attachment` gives
  ``state(data)``, ``set_state(data, q)``, ``readings(data)`` and ``step(data)`` (one tick:
  the command written into ``data.ctrl``).

See docs/api.md and examples/embed_mujoco.py.
"""
from __future__ import annotations

from lexstack.runtime.embedding import AttachError, Attachment, JointMap, attach
from lexstack.runtime.world import scene_spec


def scene(controller, scenario=None, *, physics_dt: float | None = None):
    """lexstack's MuJoCo scene for ``controller`` (a :class:`lexstack.Controller`) as an uncompiled
    ``mujoco.MjSpec``: with ``scenario`` (a ``Scenario``; default the controller's own) its
    obstacles and floor. ``physics_dt`` [s] is the physics step (default 2 ms in velocity mode,
    the control period in torque mode)."""
    chosen = scenario if scenario is not None else controller.scenario
    return scene_spec(controller.robot, controller.compiled, chosen, physics_dt).spec


__all__ = ["AttachError", "Attachment", "JointMap", "attach", "scene"]
