scenario: balance-test2
description: >
  Right-hand reach to a nearer target with fast gains (thesis §3.5.4, Table 3.4): the capture point is
  pushed to the border by the CoM velocity; both controllers can reach the target.
robot: talos
duration: 3 s
seed: 12
initial: {state: half_sitting}
targets:
  target: {position: "[0.18, 0.23, -0.03] m", relative: true}
overrides:
  reach: {kp: 40 /s^2}
