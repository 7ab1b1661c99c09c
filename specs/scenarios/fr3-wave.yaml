scenario: fr3-wave
description: >
  The FR3 from an upright pose (joint 4 and 6 at ±90°: where franka-sim starts the arm) through two
  poses and back in 10 s, for specs/fr3_trajectory.stack; the third pose would put the flange inside
  the spec's ball, so the damper holds it 3 cm off.
robot: fr3
duration: 10 s
initial: {q: [0, 0, 0, -1.571, 0, 1.571, 0.785]}
trajectory:
  reference: wave
  waypoints:
    - {q: [0, 0, 0, -1.571, 0, 1.571, 0.785]}
    - {q: [0.6, -0.5, 0, -2.0, 0, 1.8, 0.785], duration: 3 s}
    - {q: [-0.6, -0.4, 0, -1.9, 0, 1.6, 0.785], duration: 4 s}
    - {q: [0, 0, 0, -1.571, 0, 1.571, 0.785], duration: 3 s}
