scenario: balance-test2-errors
description: >
  balance-test2 with a controller model that is off: every link's mass by up to 9 % and its CoM by up to
  10 mm per axis (uniform, seeded), inside the 10 %/10 mm polytopes of the bundled robust, robust-all and
  chance specs; the simulator keeps the true model. Used for the figures of docs/balance.md.
robot: talos
duration: 3 s
seed: 12
initial: {state: half_sitting}
targets:
  target: {position: "[0.18, 0.23, -0.03] m", relative: true}
model_errors: {mass: 9 %, com: 10 mm, seed: 3}
overrides:
  reach: {kp: 40 /s^2}
