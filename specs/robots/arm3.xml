<!-- A small 3-joint arm in MJCF for lexstack's tests and examples: yaw, pitch, pitch, capsule links.
     Masses and inertias are explicit so that pinocchio and MuJoCo read the same model. -->
<mujoco model="arm3">
  <compiler angle="radian"/>
  <worldbody>
    <body name="base_link" pos="0 0 0">
      <geom name="base_geom" type="cylinder" size="0.06 0.05" pos="0 0 0.05"/>
      <body name="link1" pos="0 0 0.1">
        <joint name="joint1" type="hinge" axis="0 0 1" range="-3 3"/>
        <inertial pos="0 0 0.1" mass="2.0" diaginertia="0.01 0.01 0.004"/>
        <geom name="link1_geom" type="capsule" fromto="0 0 0 0 0 0.2" size="0.04"/>
        <body name="link2" pos="0 0 0.2">
          <joint name="joint2" type="hinge" axis="0 1 0" range="-2 2"/>
          <inertial pos="0.15 0 0" mass="1.5" diaginertia="0.002 0.012 0.012"/>
          <geom name="link2_geom" type="capsule" fromto="0 0 0 0.3 0 0" size="0.035"/>
          <body name="link3" pos="0.3 0 0">
            <joint name="joint3" type="hinge" axis="0 1 0" range="-2.5 2.5"/>
            <inertial pos="0.12 0 0" mass="0.8" diaginertia="0.001 0.005 0.005"/>
            <geom name="link3_geom" type="capsule" fromto="0 0 0 0.25 0 0" size="0.03"/>
            <body name="tool" pos="0.25 0 0">
              <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="user_motor1" joint="joint1"/>
  </actuator>
</mujoco>
