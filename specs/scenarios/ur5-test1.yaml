scenario: ur5-test1
description: >
  Home to pick with a box in the way of the upper arm (thesis §2.5.1.1, Fig. 2.10-2.12).
  With the velocity damper the arm never touches the box and tracking stalls in a local minimum;
  without it (--disable velocity_damper) the arm hits the box.
robot: ur5
duration: 14 s
seed: 1
initial: {q: "[0, -90, 0, -90, 0, 0] deg"}
trajectory:
  reference: trajectory
  waypoints:
    - {q: "[0, -90, 0, -90, 0, 0] deg"}
    - {q: "[0, -40, 60, -110, -90, 0] deg", duration: 8 s}
obstacles:
  - box: {name: box, position: "[0.0, 0.3, 0.45] m", size: "[0.3, 0.1, 0.3] m"}
