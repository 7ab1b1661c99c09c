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
  # in front of the upper arm, at the height of the skin ring, as the arm swings forward
  - box: {name: box, position: "[19, 13.6, 18] cm", size: "[10, 20, 14] cm"}
