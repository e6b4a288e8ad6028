<!--
  A six-joint rigid arm under joint position servos (nacjax): the kind of arm of MuJoCo
  Menagerie and of most industrial and collaborative robots, and the case of the paper's
  Discussion. Each joint's servo is a MuJoCo `general` actuator with an affine bias,

      torque = clip(kp (theta_c - theta) - kv theta', forcerange),

  so the arm obeys M(theta) theta'' + C theta' + G + (D + K_d) theta' = K_p (theta_c - theta),
  the torque limited. nacjax reads K_p (gainprm), K_d (-biasprm[2]) and the limits.

  Geometry and masses (primitives only; SI units): a 0.15 m base column, a 0.40 m upper
  arm (2.5 kg), a 0.35 m forearm (1.6 kg), a three-joint wrist (0.9, 0.6, 0.3 kg) and a
  massless payload body at the flange whose mass nacjax sets at run time. Servo gains as
  a collaborative arm's: K_p 2000 N m/rad (shoulder, elbow) to 400 (wrist), K_d a tenth of
  K_p, torque limits 87 N m and 12 N m. Every joint mode is overdamped. Timestep 1 ms: a
  control rate of 100 Hz is 10 physics steps, 1 kHz one.
-->
<mujoco model="servo_arm">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.75 0.75 0.78 1"/>
    <joint damping="0.5" armature="0.05"/>
    <general biastype="affine" forcelimited="true"/>
  </default>
  <custom>
    <numeric name="velocity_limit" data="2.0 2.0 2.5 3.0 3.0 3.0"/>
  </custom>
  <worldbody>
    <light pos="0 -2 2" dir="0 1 -1"/>
    <geom name="pedestal" type="cylinder" size="0.08 0.05" pos="0 0 0.05"/>
    <body name="base" pos="0 0 0.1">
      <joint name="j1" axis="0 0 1" range="-2.8 2.8"/>
      <inertial pos="0 0 0.07" mass="3.0" diaginertia="0.012 0.012 0.008"/>
      <geom type="cylinder" size="0.06 0.075" pos="0 0 0.075"/>
      <body name="upper_arm" pos="0 0 0.15">
        <joint name="j2" axis="0 1 0" range="-1.7 1.7"/>
        <inertial pos="0 0 0.2" mass="2.5" diaginertia="0.036 0.036 0.003"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.045"/>
        <body name="forearm" pos="0 0 0.4">
          <joint name="j3" axis="0 1 0" range="-2.6 2.6"/>
          <inertial pos="0 0 0.175" mass="1.6" diaginertia="0.017 0.017 0.0015"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.35" size="0.035"/>
          <body name="wrist1" pos="0 0 0.35">
            <joint name="j4" axis="0 0 1" range="-2.8 2.8" damping="0.1" armature="0.01"/>
            <inertial pos="0 0 0.04" mass="0.9" diaginertia="0.0012 0.0012 0.0008"/>
            <geom type="cylinder" size="0.035 0.04" pos="0 0 0.04"/>
            <body name="wrist2" pos="0 0 0.08">
              <joint name="j5" axis="0 1 0" range="-2.0 2.0" damping="0.1" armature="0.01"/>
              <inertial pos="0 0 0.04" mass="0.6" diaginertia="0.0007 0.0007 0.0004"/>
              <geom type="capsule" fromto="0 0 0 0 0 0.08" size="0.03"/>
              <body name="wrist3" pos="0 0 0.08">
                <joint name="j6" axis="0 0 1" range="-2.8 2.8" damping="0.1" armature="0.01"/>
                <inertial pos="0 0 0.02" mass="0.3" diaginertia="0.0002 0.0002 0.0002"/>
                <geom type="cylinder" size="0.03 0.02" pos="0 0 0.02"/>
                <body name="payload" pos="0 0 0.06">
                  <geom name="payload_geom" type="sphere" size="0.03" rgba="0.9 0.6 0.1 0.5"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <general name="j1" joint="j1" gainprm="2000" biasprm="0 -2000 -200" forcerange="-87 87"/>
    <general name="j2" joint="j2" gainprm="2000" biasprm="0 -2000 -200" forcerange="-87 87"/>
    <general name="j3" joint="j3" gainprm="1500" biasprm="0 -1500 -150" forcerange="-87 87"/>
    <general name="j4" joint="j4" gainprm="400" biasprm="0 -400 -40" forcerange="-12 12"/>
    <general name="j5" joint="j5" gainprm="400" biasprm="0 -400 -40" forcerange="-12 12"/>
    <general name="j6" joint="j6" gainprm="400" biasprm="0 -400 -40" forcerange="-12 12"/>
  </actuator>
</mujoco>
