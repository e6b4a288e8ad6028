"""The whole training recipe: excite, collect, train, check, save.

``train_plant`` is what ``nacjax train`` runs. Its defaults reproduce the
networks shipped in ``assets/networks/`` (see ``NETWORK_DEFAULTS``).
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

from nacjax import checkpoint, plants
from nacjax.learning.dataset import Dataset, collect
from nacjax.learning.excitation import (
    MultisineExcitation,
    SinusoidExcitation,
    multisine_commands,
    sinusoid_commands,
)
from nacjax.learning.train import TrainConfig, train
from nacjax.networks import NetworkConfig, RegressorNetwork

PLANTS = ("baxter", "pendulum")

# Training defaults of the shipped networks, per plant. The paper's 5 epochs leave
# the Baxter network's test error at ~10 % of the command's spread; the shipped
# networks train longer (the only change), see README "Offline training".
NETWORK_DEFAULTS = {
    "baxter": TrainConfig(epochs=100),
    "pendulum": TrainConfig(epochs=100),
}


def load_target_plant(
    plant: str | None = None, model: str | Path | None = None
) -> tuple[str, plants.Plant]:
    """``(name, Plant)`` for ``--plant`` or ``--model``."""
    if model is not None:
        return Path(model).stem, plants.load_plant(model)
    if plant not in PLANTS:
        raise ValueError(f"plant must be one of {PLANTS} (or give a model file), got {plant!r}")
    return plant, getattr(plants, plant)()


def excitation_for(
    plant: plants.Plant, seed: int = 0, n_traj: int | None = None, n_samples: int | None = None
):
    """Commands and their config: a multisine for one joint, sinusoids for an arm."""
    if plant.n_joints == 1:
        cfg = MultisineExcitation(**({"n_samples": n_samples} if n_samples else {}), seed=seed)
        return multisine_commands(plant.control_dt, cfg), {
            "kind": "schroeder_multisine",
            **dataclasses.asdict(cfg),
        }
    kw = {k: v for k, v in (("n_traj", n_traj), ("n_samples", n_samples)) if v}
    cfg = SinusoidExcitation(seed=seed, **kw)
    return sinusoid_commands(plant.joint_range, plant.control_dt, cfg), {
        "kind": "sinusoids",
        **dataclasses.asdict(cfg),
    }


def train_plant(
    out: str | Path,
    plant: str | None = None,
    model: str | Path | None = None,
    train_config: TrainConfig | None = None,
    network_config: NetworkConfig | None = None,
    data: str | Path | None = None,
    seed: int = 0,
    n_traj: int | None = None,
    n_samples: int | None = None,
    progress: bool = True,
) -> dict:
    """Collect data (or load ``data``), train, save ``dataset.npz``, ``network/``, ``report.json``."""
    out = Path(out)
    name, p = load_target_plant(plant, model)
    t0 = time.perf_counter()
    if data is not None:
        ds = Dataset.load(data)
    else:
        commands, exc_cfg = excitation_for(p, seed, n_traj, n_samples)
        ds = collect(p, commands, config={"excitation": exc_cfg})
        ds.save(out / "dataset.npz")
    ds.validate(p.joint_range)
    if ds.n_joints != p.n_joints:
        raise ValueError(f"data set has {ds.n_joints} joints, {p.path} has {p.n_joints}")
    collect_s = time.perf_counter() - t0
    tcfg = train_config or NETWORK_DEFAULTS.get(name, TrainConfig())
    ncfg = network_config or NetworkConfig(n_joints=p.n_joints)
    result = train(RegressorNetwork(ncfg), ds, tcfg, progress=progress)
    report = {"plant": p.path, "collect_seconds": collect_s, **result.report}
    checkpoint.save(
        out / "network",
        ncfg,
        result.params,
        result.opt_state,
        {"train": dataclasses.asdict(tcfg), "dataset": ds.config, "report": report},
    )
    (out / "report.json").write_text(json.dumps(report, indent=1))
    return report
