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
  # above and inside the upper arm's sweep, half way through the pan motion
  - sphere: {name: ball, position: "[0.9, 15, 30] cm", radius: 5 cm}
