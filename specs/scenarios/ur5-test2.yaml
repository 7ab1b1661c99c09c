scenario: ur5-test2
description: >
  Pick to place with an obstacle near the path (thesis §2.5.1.2, Fig. 2.13-2.15). With the damper
  the arm deforms its path, never touches, and the joint error converges to zero.
robot: ur5
duration: 14 s
seed: 2
initial: {q: "[0, -40, 60, -110, -90, 0] deg"}
trajectory:
  reference: trajectory
  waypoints:
    - {q: "[0, -40, 60, -110, -90, 0] deg"}
    - {q: "[90, -40, 60, -110, -90, 0] deg", duration: 6 s}
obstacles:
  - box: {name: box, position: "[0.25, 0.25, 0.55] m", size: "[0.1, 0.1, 0.1] m"}
