# ODRI Solo12 (example-robot-data) standing on its four feet: point contacts (a 3-D force each, in a
# friction pyramid about the floor's normal; the feet's frames are tilted 46 degrees, the normal is the
# floor's), the capture point inside the feet's quadrilateral, the base held at its pose at start.
robot: {model: solo12, base: floating}
control: {mode: torque, dt: 2 ms}

contacts:
  FL: {point_contact: {frame: FL_FOOT, normal: [0, 0, 1], mu: 0.7, radius: 1.6 cm, kp: 30 /s^2, kd: 10 /s}}
  FR: {point_contact: {frame: FR_FOOT, normal: [0, 0, 1], mu: 0.7, radius: 1.6 cm, kp: 30 /s^2, kd: 10 /s}}
  HL: {point_contact: {frame: HL_FOOT, normal: [0, 0, 1], mu: 0.7, radius: 1.6 cm, kp: 30 /s^2, kd: 10 /s}}
  HR: {point_contact: {frame: HR_FOOT, normal: [0, 0, 1], mu: 0.7, radius: 1.6 cm, kp: 30 /s^2, kd: 10 /s}}

references:
  base_pose: {frame_target: {relative: true}}          # the base's pose at start

stack:
  - level: dynamics
    hard: true
    tasks:
      - equations_of_motion: {contacts: [FL, FR, HL, HR]}
  - level: constraints
    tasks:
      - torque_limits: {}
      - joint_limits: {braking: 200 rad/s^2}
      - friction_cone: {contacts: [FL, FR, HL, HR]}
  - level: balance
    tasks:
      - capture_point: {support: [FL, FR, HL, HR], margin: 1 cm}
  - level: tasks
    tasks:
      - com: {target: initial, kp: 100 /s^2, kd: 20 /s, weight: 1}
      - frame_orientation: {frame: base_link, target: base_pose, kp: 100 /s^2, kd: 20 /s, weight: 1}
      - posture: {reference: initial, kp: 50 /s^2, weight: 1e-2}
      - force_regularization: {contacts: [FL, FR, HL, HR], weight: 1e-4}
