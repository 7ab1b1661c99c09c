<mujocoinclude>
  <asset>
    <material name="dark_gray" rgba="0.2 0.2 0.22 1"/>
    <material name="orange" rgba="0.95 0.5 0.1 1"/>
    <mesh name="shoulder" file="shoulder.stl"/>
    <mesh name="upper_arm" file="upper_arm.stl"/>
    <mesh name="forearm" file="forearm.stl"/>
  </asset>
</mujocoinclude>
