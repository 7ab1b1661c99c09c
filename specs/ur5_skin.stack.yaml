# The same controller as ur5_skin.stack, in the YAML form — thesis §2.4.4, Table 2.1.
robot: {model: ur5}
control: {mode: velocity, dt: 10 ms}

sensors:
  skin:
    proximity_ring: {link: upper_arm_link, cells: 8, radius: 6 cm, at: 20 cm, range: 6 cm,
                     rays: 5, cone: 22.5 deg,   # 5 rays model each cell's IR cone
                     hold: 50 ms, approach: 0.5 m/s}   # lost returns held (ur5_skin.stack)

references:
  trajectory:
    joint_trajectory: {}      # waypoints come from the scenario

stack:
  - level: joint_limits                                          # T1, with the URDF's 3.15 rad/s
    tasks: [joint_limits: {gain: 0.2 /s}, velocity_limits: {}]
  - velocity_damper: {sensors: skin, d_min: 58 mm, gain: 0.1 /s, along: rays}   # T2, eq. 2.10, along every ray of a cell
  - posture: {reference: trajectory, gain: 1 /s}                   # T3
