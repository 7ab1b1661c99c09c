scenario: ur5-cell-20min-noisy
description: >
  ur5-cell-20min with a skin that reads like a real one: every one of the 160 cells (a small
  time-of-flight ranging cell of 20 cm range stands for them) reads the true distance with
  Gaussian noise of 5 mm (one standard deviation), loses 5 % of its returns (read as nothing
  seen) and reports 30 ms late. These are this project's assumed figures for such a cell, not a
  datasheet's. The same hand, crossings and seed as ur5-cell-20min: compare ur5_pickplace_noisy.stack
  (the controller declaring that noise) with ur5_pickplace.stack on both scenarios.
robot: ur5
duration: 1200 s
seed: 7
initial: {q: "[-60, -60, 90, -120, -90, 0] deg"}
trajectory:
  reference: trajectory
  waypoints:
    - {q: "[-60, -60, 90, -120, -90, 0] deg"}
    - {q: "[60, -60, 90, -120, -90, 0] deg"}
obstacles:
  - crossings:
      name: hand
      radius: 4 cm
      length: 18 cm
      every: 6 s
      speed_min: 0.1 m/s
      speed_max: 0.5 m/s
      entry_min: "[95, -30, 20] cm"
      entry_max: "[105, 30, 40] cm"
      reach_min: "[45, -25, 20] cm"
      reach_max: "[65, 25, 35] cm"
      dwell: 4 s
      halt: 2 cm
skin_models:
  - {sensor: skin, noise: 5 mm, dropout: 5 %, lag: 30 ms}
