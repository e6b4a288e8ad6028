<!-- Three links on series-elastic joints (springs as position actuators, light joint
     damping): the kind of arm the paper's eq. 1 models. Written for the own-robot check;
     nothing in nacjax was tuned on it. -->
<mujoco model="elastic3">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="l1">
      <joint name="j1" axis="0 1 0" range="-1.6 1.6" damping="0.3"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03" mass="1.5"/>
      <body name="l2" pos="0 0 -0.3">
        <joint name="j2" axis="0 1 0" range="-2 2" damping="0.2"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.025" mass="1.0"/>
        <body name="l3" pos="0 0 -0.3">
          <joint name="j3" axis="1 0 0" range="-2 2" damping="0.1"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02" mass="0.5"/>
          <body name="payload" pos="0 0 -0.3"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position joint="j1" kp="150"/>
    <position joint="j2" kp="100"/>
    <position joint="j3" kp="60"/>
  </actuator>
</mujoco>
