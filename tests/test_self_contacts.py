"""The count of training states in which the arm touches itself: a three-link arm folded
back onto its first link touches it (MuJoCo C's collision detection), straight or
slightly bent it does not, though the file turns contacts off for the simulation."""

import numpy as np

from nacjax.training.dataset import self_contacts

FOLD = """<mujoco>
  <option timestep="0.001"><flag contact="disable"/></option>
  <worldbody>
    <body name="l1">
      <joint name="j1" type="hinge" axis="0 0 1" range="-3 3"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
      <body name="l2" pos="0.3 0 0">
        <joint name="j2" type="hinge" axis="0 0 1" range="-3 3"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
        <body name="l3" pos="0.3 0 0">
          <joint name="j3" type="hinge" axis="0 0 1" range="-3 3"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position joint="j1" kp="100"/><position joint="j2" kp="100"/><position joint="j3" kp="100"/>
  </actuator>
</mujoco>"""


def test_a_folded_arm_touches_itself(tmp_path):
    path = tmp_path / "fold.xml"
    path.write_text(FOLD)
    q = np.array([[[0.0, 0.0, 0.0], [0.0, 2.6, 2.6], [0.0, 0.5, 0.0], [0.0, -2.6, -2.6]]])
    out = self_contacts(path, q, stride=1)
    assert out == {"checked": 4, "touching": 2, "fraction": 0.5}
