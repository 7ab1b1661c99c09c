<mujocoinclude>
  <default>
    <default class="wild_arm">
      <joint damping="2" armature="0.05" frictionloss="0.5"/>
      <geom type="mesh" material="dark_gray"/>
      <position kp="200" forcerange="-80 80"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2"/>
      </default>
      <default class="collision">
        <geom group="3"/>
      </default>
      <default class="large">
        <joint damping="3"/>
        <position kp="400"/>
      </default>
      <default class="small">
        <position kp="100" forcerange="-30 30"/>
      </default>
    </default>
  </default>
</mujocoinclude>
