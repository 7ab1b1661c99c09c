scenario: solo12-push
description: >
  Solo12 stands for 10 s on its four feet and is pushed sideways with 20 N for 0.1 s at 3 s, then
  forwards with 20 N at 6 s (a 2.5 kg robot: 0.8 m/s of base velocity if nothing held it).
robot: solo12
duration: 10 s
initial: {state: standing}
perturbations:
  - {body: base_link, force: "[0, 20, 0] N", at: 3 s, duration: 0.1 s}
  - {body: base_link, force: "[20, 0, 0] N", at: 6 s, duration: 0.1 s}
fall: {base_height: 10 cm, foot_tilt: 90 deg}
