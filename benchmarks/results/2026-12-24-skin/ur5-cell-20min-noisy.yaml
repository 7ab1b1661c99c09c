scenario: ur5-cell-20min-noisy
description: >
  20 simulated minutes of pick -> place -> pick cycles (a 120 deg pan at 0.5 rad/s) while a person's
  forearm and hand (a capsule, radius 4 cm, 18 cm long) crosses into the workspace about every 6 s,
  at 0.1-0.5 m/s, seeded: it comes from in front of the robot, reaches into the region the wrist
  sweeps through, stays 4 s and goes back. The hand is cautious: it waits rather than come nearer
  than 2 cm to the robot. Compare ur5_pickplace.stack (damper + replanning) with
  ur5_pickplace_damper.stack, ur5_pickplace_stop.stack and ur5_pickplace_ssm.stack.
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
