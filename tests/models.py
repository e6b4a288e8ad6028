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

# A two-link arm under joint position servos as Menagerie publishes its arms: the
# `implicit` integrator, `general` actuators with kv and torque limits, a gripper finger
# on a slide joint driven through a tendon, and a keyframe.
SERVO_GRIPPER = """
<mujoco model="servo_gripper">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="implicit"/>
  <default>
    <general biastype="affine"/>
  </default>
  <worldbody>
    <body name="l1">
      <joint name="j1" type="hinge" axis="0 1 0" range="-1.5 1.5" damping="0.2"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.03" mass="2"/>
      <body name="l2" pos="0 0 -0.3">
        <joint name="j2" type="hinge" axis="0 1 0" range="-2 2" damping="0.1"/>
        <geom type="capsule" fromto="0 0 0 0 0 -0.3" size="0.02" mass="1"/>
        <body name="payload" pos="0 0 -0.3"/>
        <body name="finger" pos="0 0 -0.3">
          <joint name="finger" type="slide" axis="1 0 0" range="0 0.04"/>
          <geom type="box" size="0.01 0.01 0.02" mass="0.05"/>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="grip"><joint joint="finger" coef="1"/></fixed>
  </tendon>
  <actuator>
    <general name="j1" joint="j1" gainprm="400" biasprm="0 -400 -40" forcerange="-15 15"/>
    <general name="j2" joint="j2" gainprm="300" biasprm="0 -300 -30" forcerange="-6 6"/>
    <general name="grip" tendon="grip" gainprm="10" biasprm="0 -10 -1"/>
  </actuator>
  <keyframe><key name="home" qpos="0.1 0.2 0.01"/></keyframe>
</mujoco>
"""
