scenario: fr3-home
description: >
  A Franka Research 3 starting at rest in its home pose (the pose Franka's Desk moves it to), for the
  FR3 specs in lexstack's own simulation; on the robot the driver starts from the robot's state.
robot: fr3
duration: 3 s
initial: {q: [0, -0.785, 0, -2.356, 0, 1.571, 0.785]}
