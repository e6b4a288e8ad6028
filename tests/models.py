"""Small MJCF models the tests write to disk."""

TWO_LINK = """
<mujoco model="two_link">
  <compiler angle="radian"/>
  <option timestep="0.001"/>
  <worldbody>
    <body name="l1">
      <joint name="j1" type="hinge" axis="0 1 0" range="-1.5 1.5" damping="0.5"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02" mass="1"/>
      <body name="l2" pos="0 0 -0.3">
        <joint name="j2" type="hinge" axis="0 1 0" range="-2 2" damping="0.3"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02" mass="0.5"/>
        <body name="payload" pos="0 0 -0.3"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position joint="j1" kp="100"/>
    <position joint="j2" kp="60"/>
  </actuator>
</mujoco>
"""
