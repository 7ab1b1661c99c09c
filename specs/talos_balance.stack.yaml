# Whole-body reaching while balancing: classic TSID with capture-point bounds (thesis §3.3, eq. 3.1–3.2,
# Table 3.2). Talos (example-robot-data talos_reduced) stands in for HRP-2.
robot: {model: talos, base: floating}
control: {mode: torque, dt: 2 ms}

contacts:
  left_sole:
    sole:
      frame: left_sole_link
      corners: [[0.1, 0.065, 0], [0.1, -0.065, 0], [-0.1, -0.065, 0], [-0.1, 0.065, 0]]
      mu: 0.3
      kp: 30 /s^2      # pull the sole back to its pose at start: acceleration-level contacts drift
      kd: 10 /s

  right_sole:
    sole:
      frame: right_sole_link
      corners: [[0.1, 0.065, 0], [0.1, -0.065, 0], [-0.1, -0.065, 0], [-0.1, 0.065, 0]]
      mu: 0.3
      kp: 30 /s^2      # pull the sole back to its pose at start: acceleration-level contacts drift
      kd: 10 /s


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
      - acceleration_limits: {max: 30 rad/s^2}   # Table 3.2 has 10 for HRP-2; Talos needs more to stop a reach (docs/balance.md)
      - joint_limits: {joints: ["leg_*", "torso_*", "arm_*", "head_*"], braking: 30 rad/s^2}   # grippers rest on their limits; braking: docs/balance.md
      - velocity_limits: {max: 9.14 rad/s}
      - friction_cone: {contacts: [left_sole, right_sole]}
  - level: balance        # below the physical constraints: a lost balance never asks for pulling feet
    tasks:
      - capture_point: {support: [left_sole, right_sole], margin: 2 mm, horizon: 20 ms}   # eq. 3.2's Δt: 20 ms, not Table 3.2's 2 ms (docs/balance.md)
  - level: tasks
    tasks:
      - frame_position: {name: reach, frame: gripper_right_base_link, target: target, kp: 10 /s^2, weight: 1}
      - posture: {reference: initial, kp: 30 /s^2, weight: 1e-2}
      - force_regularization: {contacts: [left_sole, right_sole], weight: 1e-5}
