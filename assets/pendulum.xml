<!--
  Single flexible-joint pendulum (nacjax). The link hangs from a hinge about the
  y axis (theta = 0 straight down) and is driven through a torsional spring of
  stiffness k_p from the motor position theta_m, the outer-loop model of the paper
  (eq. 1 with the motor position perfectly tracked):

      I theta'' + m g l_c sin(theta) + tau_friction(theta') = k_p (theta_m - theta)

  Parameters (SI units):
    m    = 1.0 kg            link mass
    L    = 0.5 m             link length (uniform rod)
    l_c  = 0.25 m            pivot to centre of mass
    I_c  = m L^2 / 12        = 0.0208333 kg m^2 about the centre of mass
    I    = I_c + m l_c^2     = 0.0833333 kg m^2 about the pivot
    k_p  = 50 N m/rad        spring (position actuator kp): 3.9 Hz natural frequency
    g    = 9.81 m/s^2
  The hinge has no damping here: friction (viscous + Coulomb, or Stribeck) is a
  pure function of the joint velocity that nacjax applies through qfrc_applied.
  Timestep 0.5 ms: omega dt = 0.012, far inside the stable range of the integrator,
  and close to the exact ODE solution (tests/test_pendulum_ode.py).
-->
<mujoco model="pendulum">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.0005" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable"/>
  </option>
  <default>
    <geom contype="0" conaffinity="0"/>
  </default>
  <custom>
    <numeric name="velocity_limit" data="10"/>
  </custom>
  <worldbody>
    <light pos="0 -2 2" dir="0 1 -1"/>
    <body name="link" pos="0 0 0">
      <joint name="hinge" type="hinge" axis="0 1 0" range="-3.0 3.0"/>
      <inertial pos="0 0 -0.25" mass="1.0" diaginertia="0.0208333333333 0.0208333333333 0.0001"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" rgba="0.2 0.4 0.8 1"/>
      <body name="payload" pos="0 0 -0.5">
        <geom name="payload_geom" type="sphere" size="0.03" rgba="0.9 0.6 0.1 0.5"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="hinge" joint="hinge" kp="50"/>
  </actuator>
</mujoco>
