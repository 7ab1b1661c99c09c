# UR5 covered with 320 proximity cells over the whole arm — the thesis' full skin (§2.5.1),
# which its solver could not handle (§2.6.2). Same gains as Table 2.1.
robot: {model: ur5}
control: {mode: velocity, dt: 10 ms}

sensors:
  skin:
    link_cover:
      links: [shoulder_link, upper_arm_link, forearm_link, wrist_1_link, wrist_2_link, wrist_3_link]
      cells: 320
      range: 6 cm

references:
  trajectory:
    joint_trajectory: {}

stack:
  - level: joint_limits                                          # T1, with the URDF's 3.15 rad/s
    tasks: [joint_limits: {gain: 0.2 /s}, velocity_limits: {}]
  - velocity_damper: {sensors: skin, d_min: 58 mm, gain: 0.1 /s}
  - posture: {reference: trajectory, gain: 1 /s}
