scenario: ur5-infeasible
description: >
  Synthetic distances (thesis §2.5.2). 0-10 s: one cell approaches d_min while the others read 0.6 m;
  its damper row is obeyed (Fig. 2.16). 10-20 s: every cell reads d_min + 1 mm and one crosses d_min,
  making the damper rows infeasible; the hierarchy still returns a least-violation command (Fig. 2.17).
robot: ur5
duration: 20 s
seed: 3
initial: {q: "[0, -90, 0, -90, 0, 0] deg"}
trajectory:
  reference: trajectory
  waypoints:
    - {q: "[0, -90, 0, -90, 0, 0] deg"}
    - {q: "[0, -50, 0, -90, 0, 0] deg", duration: 5 s}
    - {q: "[0, -90, 0, -90, 0, 0] deg", duration: 5 s}
    - {q: "[0, -50, 0, -90, 0, 0] deg", duration: 5 s}
    - {q: "[0, -90, 0, -90, 0, 0] deg", duration: 5 s}
synthetic_distances:
  sensor: skin
  default:
    - {time: 0 s, distance: 0.6 m}
    - {time: 9.99 s, distance: 0.6 m}
    - {time: 10 s, distance: 59 mm}
  cells:
    - cell: 0
      profile:
        - {time: 0 s, distance: 0.6 m}
        - {time: 4 s, distance: 59 mm}
        - {time: 10 s, distance: 59 mm}
        - {time: 14 s, distance: 50 mm}
        - {time: 20 s, distance: 50 mm}
phases:
  - {name: lone-cell, start: 0 s, end: 10 s}
  - {name: surrounded, start: 10 s, end: 20 s}
