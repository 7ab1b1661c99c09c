<!-- A 3-joint arm written the way robot files from elsewhere are (MuJoCo Menagerie, dm_control):
     assets and defaults in included files, meshes under a meshdir, materials on every geom
     (also the collision geoms, through a default class), visual geoms apart from collision
     geoms, its own actuators and sensors, and an <option> that changes contact physics.
     lexstack's tests read it to check that such a file works as it is. -->
<mujoco model="wild_arm">
  <compiler angle="radian" meshdir="assets" autolimits="true"/>
  <option integrator="implicitfast" timestep="0.005">
    <flag nativeccd="disable" gravity="enable"/>
  </option>

  <include file="wild_arm_assets.xml"/>
  <include file="wild_arm_defaults.xml"/>

  <worldbody>
    <light name="top" pos="0 0 2"/>
    <body name="base" childclass="wild_arm">
      <inertial pos="0 0 0.03" mass="4" diaginertia="0.02 0.02 0.02"/>
      <geom class="collision" type="cylinder" size="0.07 0.03" pos="0 0 0.03"/>
      <body name="shoulder" pos="0 0 0.06">
        <joint name="shoulder_pan" class="large" axis="0 0 1" range="-3.1 3.1"/>
        <inertial pos="0 0 0.06" mass="2.5" diaginertia="0.006 0.006 0.004"/>
        <geom class="visual" mesh="shoulder" material="orange"/>
        <geom class="collision" mesh="shoulder"/>
        <body name="upper_arm" pos="0 0 0.12">
          <joint name="shoulder_lift" class="large" axis="0 1 0" range="-2 2"/>
          <inertial pos="0 0 0.15" mass="2" diaginertia="0.016 0.016 0.002"/>
          <geom class="visual" mesh="upper_arm"/>
          <geom class="collision" mesh="upper_arm"/>
          <body name="forearm" pos="0 0 0.3">
            <joint name="elbow" class="small" axis="0 1 0" range="-2.5 2.5"/>
            <inertial pos="0 0 0.12" mass="1.2" diaginertia="0.007 0.007 0.001"/>
            <geom class="visual" mesh="forearm" material="orange"/>
            <geom class="collision" mesh="forearm"/>
            <site name="tool_site" pos="0 0 0.25"/>
            <body name="tool" pos="0 0 0.25"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="pan" joint="shoulder_pan" class="large"/>
    <position name="lift" joint="shoulder_lift" class="large"/>
    <position name="elbow" joint="elbow" class="small"/>
  </actuator>
  <sensor>
    <framepos name="tool_pos" objtype="site" objname="tool_site"/>
  </sensor>
</mujoco>
