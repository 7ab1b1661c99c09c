"""The UR5 skin stack in your own MuJoCo loop: you own the model and mj_step, the controller owns the tick.

lexstack.mujoco.scene gives the robot with one actuator per joint and the ur5-test2 ball as an
MjSpec; we add a table of our own, compile it ourselves and attach the controller to the model.
"""
import math

import mujoco
import numpy as np

import lexstack
import lexstack.mujoco

lexstack.limit_blas_threads(1)                            # small matrices: one BLAS thread
controller = lexstack.load("ur5_skin.stack", "ur5-test2.yaml")    # bundled spec and scenario
spec = lexstack.mujoco.scene(controller)                  # robot, actuators act_<joint>, the ball
spec.worldbody.add_geom(name="my_table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.4, 0.3, 0.02],
                        pos=[0.0, -0.55, -0.02], rgba=[0.5, 0.4, 0.3, 1])
model = spec.compile()
data = mujoco.MjData(model)
robot = lexstack.mujoco.attach(model, controller)         # joints by name, actuators by their joint
robot.set_state(data, np.radians([0, -40, 60, -110, -90, 0]))     # the pick pose, servos holding it
goal = np.radians([90, -40, 60, -110, -90, 0])
substeps = int(round(controller.dt / model.opt.timestep))
damper = [level.name for level in controller.levels].index("velocity_damper")
closest, active = math.inf, 0
for k in range(1400):                                     # 14 s at 100 Hz
    step = robot.step(data)                               # state + skin readings in, data.ctrl out
    active += bool(np.isfinite(step.levels[damper].ub).any())
    closest = min(closest, min(r.min() for r in robot.readings(data).values()))
    for _ in range(substeps):
        mujoco.mj_step(model, data)
error = np.abs(robot.state(data).q - goal).max()
print(f"final joint error {error:.2e} rad; closest reading {closest * 1000:.1f} mm; damper rows active "
      f"on {active} ticks; {controller.counters['relaxed_ticks']} relaxed, "
      f"{controller.counters['fallback_ticks']} fallback ticks")
