# Whole-body reaching while balancing, robust to inertial-parameter errors (thesis §3.4, eqs. 3.3–3.6).
# Identical to talos_balance.stack.yaml except for the robust capture-point bounds.
robot: {model: talos, base: floating}
control: {mode: torque, dt: 2 ms}

contacts:
  left_sole:
    sole:
      frame: left_sole_link
      corners: [[0.1, 0.065, 0], [0.1, -0.065, 0], [-0.1, -0.065, 0], [-0.1, 0.065, 0]]
      mu: 0.3
  right_sole:
    sole:
      frame: right_sole_link
      corners: [[0.1, 0.065, 0], [0.1, -0.065, 0], [-0.1, -0.065, 0], [-0.1, 0.065, 0]]
      mu: 0.3

uncertainties:
  links:
    polytope: {links: ["*"], mass: 10 %, com: 10 mm}   # the sweep widens these to the trial's bounds

references:
  target:
    frame_target: {position: [0.3, 0, 0], relative: true}   # the scenario sets the reach target

stack:
  - level: dynamics
    hard: true
    tasks:
      - equations_of_motion: {contacts: [left_sole, right_sole]}
  - level: constraints
    tasks:
      - torque_limits: {}
      - acceleration_limits: {max: 10 rad/s^2}
      - joint_limits: {}
      - velocity_limits: {max: 9.14 rad/s}
      - friction_cone: {contacts: [left_sole, right_sole]}
      - capture_point: {support: [left_sole, right_sole], robust: [links]}
  - level: tasks
    tasks:
      - frame_position: {name: reach, frame: gripper_right_base_link, target: target, kp: 10 /s^2, weight: 1}
      - posture: {reference: initial, kp: 10 /s^2, weight: 1e-2}
      - force_regularization: {contacts: [left_sole, right_sole], weight: 1e-5}
