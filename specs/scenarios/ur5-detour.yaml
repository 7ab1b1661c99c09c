scenario: ur5-detour
description: >
  A local minimum with a reachable goal. The arm, tilted forward, pans from -45 deg to +45 deg; a
  24 cm post on the table stands in the way of the upper arm, at the height of the skin ring, and
  clear of both the start and the goal. The straight joint path runs into it (--disable
  velocity_damper: contacts), the velocity damper stops the arm in front of it (ur5_skin.stack:
  no contact, the goal never reached), and a planned reference (ur5_skin_replan.stack) goes around.
robot: ur5
duration: 40 s
seed: 1
initial: {q: "[-45, -20, 40, -110, -90, 0] deg"}
trajectory:
  reference: trajectory
  waypoints:
    - {q: "[-45, -20, 40, -110, -90, 0] deg"}
    - {q: "[45, -20, 40, -110, -90, 0] deg", duration: 8 s}
obstacles:
  - box: {name: post, position: "[32.5, 15, 12] cm", size: "[8, 8, 24] cm"}
