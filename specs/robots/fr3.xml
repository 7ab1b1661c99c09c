<!-- Franka Research 3 (FR3) arm without a hand, for lexstack's controller (pinocchio reads it) and for a
     protocol-level simulator of the robot (franka-sim reads it through FR3_MJCF).
     Kinematics (the joints' placements and axes), joint position ranges, torque limits, link masses, centres
     of mass and full inertia tensors, joint damping and friction: the values Franka Robotics publishes in
     the FR3's URDF (franka_description; the model libfranka sends its clients). Velocity, acceleration and
     jerk limits are not part of MJCF: the specs state them (specs/fr3_velocity.stack). Armature 0.2 kg m²
     per joint stands for the motors' reflected rotor inertia (the URDF has none); it also keeps a 1 kHz
     simulator's joint velocity loop stable on the light wrist.
     Geometry: capsules along the links for pictures only (no contacts); fr3_link8 is the flange. -->
<mujoco model="fr3">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001"/>
  <default>
    <default class="fr3">
      <joint axis="0 0 1" damping="0.003" frictionloss="0.2" armature="0.2"/>
      <geom type="capsule" size="0.05" contype="0" conaffinity="0" group="2" mass="0" rgba="0.92 0.92 0.92 1"/>
    </default>
  </default>
  <worldbody>
    <body name="fr3_link0" childclass="fr3">
      <inertial pos="-0.0172 0.0004 0.0745" mass="2.3966" fullinertia="0.009 0.0115 0.0085 0 0.002 0"/>
      <geom fromto="0 0 0 0 0 0.2" size="0.06"/>
      <body name="fr3_link1" pos="0 0 0.333">
        <joint name="fr3_joint1" range="-2.7501 2.7501" actuatorfrcrange="-87 87"/>
        <inertial pos="0.0000004128 -0.0181251324 -0.0386035970" mass="2.9274653454"
                  fullinertia="0.023927316485107913 0.0224821613275756 0.006350098258530016 1.3317903455714081e-05 -0.00011404774918616684 -0.0019950320628240115"/>
        <geom fromto="0 0 -0.13 0 0 0"/>
        <body name="fr3_link2" quat="0.7071067811865476 -0.7071067811865476 0 0">
          <joint name="fr3_joint2" range="-1.7918 1.7918" actuatorfrcrange="-87 87"/>
          <inertial pos="0.0031828864 -0.0743221644 0.0088146084" mass="2.9355370338"
                    fullinertia="0.041938946257609425 0.02514514885014724 0.06170214472888839 0.00020257331521090626 0.004077784227179924 -0.0042252158006570156"/>
          <geom fromto="0 0 0 0 -0.316 0"/>
          <body name="fr3_link3" pos="0 -0.316 0" quat="0.7071067811865476 0.7071067811865476 0 0">
            <joint name="fr3_joint3" range="-2.9065 2.9065" actuatorfrcrange="-87 87"/>
            <inertial pos="0.0407015686 -0.0048200565 -0.0289730823" mass="2.2449013699"
                      fullinertia="0.02410142547240885 0.01974053266708178 0.019044494482244823 0.002404694559042109 -0.002856269270114313 -0.002104212683891874"/>
            <geom fromto="0 0 0 0.0825 0 0"/>
            <body name="fr3_link4" pos="0.0825 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
              <joint name="fr3_joint4" range="-3.0481 -0.1458" actuatorfrcrange="-87 87"/>
              <inertial pos="-0.0459100965 0.0630492960 -0.0085187868" mass="2.6155955791"
                        fullinertia="0.03452998321913202 0.028881621933049058 0.04125471171146641 0.01322552265982813 0.01015142998484113 -0.0009762833870704552"/>
              <geom fromto="0 0 0 -0.0825 0.384 0"/>
              <body name="fr3_link5" pos="-0.0825 0.384 0" quat="0.7071067811865476 -0.7071067811865476 0 0">
                <joint name="fr3_joint5" range="-2.8101 2.8101" actuatorfrcrange="-12 12"/>
                <inertial pos="-0.0016039605 0.0292536262 -0.0972965990" mass="2.3271207594"
                          fullinertia="0.051610278463662895 0.04787729713371481 0.016423625579357254 -0.005715173387783472 -0.0035673167625872135 0.010673985108535986"/>
                <geom fromto="0 0 -0.2 0 0 0" size="0.04"/>
                <body name="fr3_link6" quat="0.7071067811865476 0.7071067811865476 0 0">
                  <joint name="fr3_joint6" range="0.54092 4.5205" actuatorfrcrange="-12 12"/>
                  <inertial pos="0.0597131221 -0.0410294666 -0.0101692726" mass="1.8170376524"
                            fullinertia="0.005412333594383447 0.014058329545509979 0.016080817924212554 0.006193456360285834 0.0014219289306117652 -0.0013140753741120031"/>
                  <geom fromto="0 0 0 0.088 0 0" size="0.04"/>
                  <body name="fr3_link7" pos="0.088 0 0" quat="0.7071067811865476 0.7071067811865476 0 0">
                    <joint name="fr3_joint7" range="-3.0196 3.0196" actuatorfrcrange="-12 12"/>
                    <inertial pos="0.0045225817 0.0086261921 -0.0161633251" mass="0.6271432862"
                              fullinertia="0.00021092389150104718 0.00017718568002411474 5.993190599659971e-05 -2.433299114461931e-05 4.564480393778983e-05 8.744070223226438e-05"/>
                    <geom fromto="0 0 0 0 0 0.107" size="0.035"/>
                    <body name="fr3_link8" pos="0 0 0.107">
                      <inertial pos="0 0 0" mass="1e-4" diaginertia="1e-8 1e-8 1e-8"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
