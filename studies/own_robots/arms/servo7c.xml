<!-- servo7 with its four axial joints (1, 3, 5, 7) continuous: no range, as on arms whose
     wrist and forearm turn without a stop. Written for the own-robot check; nothing in
     nacjax was tuned on it. -->
<mujoco model="servo7c">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicit"/>
  <default>
    <geom contype="0" conaffinity="0"/>
    <joint armature="0.1" damping="1"/>
    <general biastype="affine"/>
    <default class="big">
      <general gainprm="4500" biasprm="0 -4500 -450" forcerange="-87 87"/>
    </default>
    <default class="mid">
      <general gainprm="3500" biasprm="0 -3500 -350" forcerange="-87 87"/>
    </default>
    <default class="small">
      <general gainprm="2000" biasprm="0 -2000 -200" forcerange="-12 12"/>
    </default>
  </default>
  <worldbody>
    <body name="link1" pos="0 0 0.33">
      <joint name="joint1" axis="0 0 1"/>
      <geom type="cylinder" size="0.06 0.1" mass="4"/>
      <body name="link2">
        <joint name="joint2" axis="0 1 0" range="-1.76 1.76"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.32" size="0.06" mass="3"/>
        <body name="link3" pos="0 0 0.32">
          <joint name="joint3" axis="0 0 1"/>
          <geom type="cylinder" size="0.055 0.05" mass="3"/>
          <body name="link4" pos="0.08 0 0">
            <joint name="joint4" axis="0 1 0" range="-3.0 -0.1"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.38" size="0.05" mass="2.5"/>
            <body name="link5" pos="-0.08 0 0.38">
              <joint name="joint5" axis="0 0 1"/>
              <geom type="cylinder" size="0.045 0.05" mass="1.5"/>
              <body name="link6">
                <joint name="joint6" axis="0 1 0" range="-0.1 3.7"/>
                <geom type="capsule" fromto="0 0 0 0.09 0 0" size="0.04" mass="1"/>
                <body name="link7" pos="0.09 0 -0.1">
                  <joint name="joint7" axis="0 0 1"/>
                  <geom type="cylinder" size="0.04 0.02" mass="0.5"/>
                  <body name="payload" pos="0 0 -0.1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general class="big" name="actuator1" joint="joint1"/>
    <general class="big" name="actuator2" joint="joint2"/>
    <general class="mid" name="actuator3" joint="joint3"/>
    <general class="mid" name="actuator4" joint="joint4"/>
    <general class="small" name="actuator5" joint="joint5"/>
    <general class="small" name="actuator6" joint="joint6"/>
    <general class="small" name="actuator7" joint="joint7"/>
  </actuator>
</mujoco>
