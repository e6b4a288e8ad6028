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


def test_states_the_arm_cannot_reach_are_left_out_of_training(tmp_path):
    """``self_contact_mask`` marks the folded states of a recording; training with it
    as ``drop`` counts only the others (training and test samples together)."""
    from nacjax import networks, training
    from nacjax.training.dataset import Dataset, self_contact_mask

    path = tmp_path / "fold.xml"
    path.write_text(FOLD)
    rng = np.random.default_rng(0)
    q = rng.uniform(-0.5, 0.5, (4, 60, 3)).astype(np.float32)
    q[1, 10:25, 1:] = 2.6  # folded back onto the first link for 15 states
    q[3, :5, 1:] = -2.6
    mask = self_contact_mask(path, q)
    assert mask.shape == (4, 60) and mask.sum() == 20
    assert mask[1, 10:25].all() and mask[3, :5].all()
    assert self_contacts(path, q, stride=3, mask=mask) == self_contacts(path, q, stride=3)
    ds = Dataset(q, q, np.zeros_like(q), np.zeros_like(q), dt=0.01, config={})
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=3, n_features=8))
    cfg = training.TrainConfig(epochs=1, batch_size=16, test_fraction=0.25)
    full = training.train(net, ds, cfg, progress=False).report
    kept = training.train(net, ds, cfg, progress=False, drop=mask).report
    test_traj = full["test_trajectories"]
    dropped_train = sum(int(mask[i].sum()) for i in range(4) if i not in test_traj)
    dropped_test = sum(int(mask[i].sum()) for i in test_traj)
    assert kept["train_samples"] == full["train_samples"] - dropped_train
    assert kept["test_samples"] == full["test_samples"] - dropped_test
