scenario: fr3-start
description: >
  A Franka Research 3 at rest upright (joints 4 and 6 at ∓90°, where franka-sim starts the arm), for
  the FR3 specs in lexstack's own simulation; on the robot the driver starts from the robot's state.
robot: fr3
duration: 10 s
initial: {q: [0, 0, 0, -1.571, 0, 1.571, 0.785]}
