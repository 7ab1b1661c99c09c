scenario: balance-test1
description: >
  Right-hand reach to a target far in front (thesis §3.5.3, Table 3.3): the capture point must reach
  the border of the support polygon. The robust controller stays inside and stops short of the target.
robot: talos
duration: 6 s
seed: 11
initial: {state: half_sitting}
targets:
  target: {position: "[0.45, 0.3, -0.2] m", relative: true}
overrides:
  reach: {kp: 1 /s^2}
