"""The whole training recipe: excite, collect, train, check, save.

``train_plant`` is what ``nacjax train`` runs. Its defaults reproduce the
networks shipped in ``assets/networks/`` (see ``NETWORK_DEFAULTS``).
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from nacjax import checkpoint, plants, references, runs
from nacjax.networks import NetworkConfig, RegressorNetwork
from nacjax.training.dataset import (
    Dataset,
    DatasetError,
    collect,
    self_contact_mask,
    self_contacts,
)
from nacjax.training.excitation import (
    MultisineExcitation,
    SinusoidExcitation,
    multisine_commands,
    sinusoid_commands,
)
from nacjax.training.train import TrainConfig, train

# Training defaults of the shipped networks, per plant. The paper's 5 epochs leave
# the Baxter network's test error at ~10 % of the command's spread; the shipped
# networks train longer (the only change), see docs/training.md.
NETWORK_DEFAULTS = {
    "baxter": TrainConfig(epochs=100),
    "baxter-rethink": TrainConfig(epochs=100),
    "pendulum": TrainConfig(epochs=100),
}
# Recipes by name: the paper's (5 epochs) and the one a model of one's own gets by
# default: until the validation error has not improved for 10 epochs (500 at most).
RECIPES = {"paper": TrainConfig(), "until-stable": TrainConfig(epochs=500, patience=10)}


def default_train_config(name: str) -> TrainConfig:
    """The training settings plant ``name`` gets unless told otherwise: a shipped
    plant's recipe, else ``RECIPES['until-stable']``."""
    return NETWORK_DEFAULTS.get(name, RECIPES["until-stable"])


def load_target_plant(
    plant: str | None = None, model: str | Path | None = None
) -> tuple[str, plants.Plant]:
    """``(name, Plant)`` for ``--plant`` or ``--model``."""
    if model is not None:
        return Path(model).stem, plants.load_plant(model)
    if plant not in plants.PLANTS:
        raise ValueError(
            f"plant must be one of {tuple(plants.PLANTS)} (or give a model file), got {plant!r}"
        )
    return plant, plants.PLANTS[plant]()


def plant_of_dataset(data: str | Path) -> tuple[str | None, str | None]:
    """``(plant, model)`` for :func:`load_target_plant`: the plant ``data`` was
    collected on (a shipped one by name, else its model file)."""
    config = Dataset.load(data).config
    path = config.get("plant")
    if not path:
        raise DatasetError(
            f"{data} does not say which plant it was collected on; give --plant or --model"
        )
    for name, make in plants.PLANTS.items():
        p = make()
        if p.path == path and plants.drive_as_dict(p.drive) == config.get("drive"):
            return name, None
    return None, path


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


PARTS = "collect-parts"
STATE = "train-state.npz"


def collect_plant(
    out: str | Path,
    plant: str | None = None,
    model: str | Path | None = None,
    seed: int = 0,
    n_traj: int | None = None,
    n_samples: int | None = None,
    resume: bool = False,
    progress: bool = True,
    chunk: int = 8,
    force: bool = False,
) -> tuple[plants.Plant, Dataset]:
    """Excite the plant and write ``out/dataset.npz``; ``(plant, dataset)``.

    Trajectories run ``chunk`` at a time, each chunk saved under ``out/collect-parts/``
    as it finishes; with ``resume`` an interrupted collection continues from the
    saved chunks. The output folder follows :mod:`nacjax.runs`' rules.
    """
    out = Path(out)
    _, p = load_target_plant(plant, model)
    settings = {"plant": p.path, "seed": seed, "n_traj": n_traj, "n_samples": n_samples}
    _claim(out, settings, "dataset.npz", "collection", resume, force)
    return p, _collect_into(out, p, seed, n_traj, n_samples, resume, progress, chunk)


def _claim(out: Path, settings: dict, finished: str, what: str, resume: bool, force: bool):
    """``out`` for this run (:func:`nacjax.runs.start`); its partial files are the
    collection's saved chunks and the training state of the last epoch."""
    return runs.start(
        out,
        settings,
        what=what,
        finished=finished,
        partial=(PARTS, STATE),
        resume=resume,
        force=force,
    )


def _collect_into(out: Path, p, seed, n_traj, n_samples, resume, progress, chunk=8) -> Dataset:
    commands, exc_cfg = excitation_for(p, seed, n_traj, n_samples)
    commands = np.asarray(commands, np.float32)
    if resume and (out / "dataset.npz").is_file() and not (out / PARTS).exists():
        try:
            done = Dataset.load(out / "dataset.npz")
        except DatasetError:
            done = None
        if done is not None and done.config.get("plant") == p.path:
            if np.array_equal(done.theta_m, commands):
                return done
    ds = collect(
        p,
        commands,
        config={"excitation": exc_cfg},
        parts_dir=out / PARTS,
        chunk=chunk,
        progress=progress,
    )
    ds.save(out / "dataset.npz")
    shutil.rmtree(out / PARTS, ignore_errors=True)
    return ds


HELD_OUT_SEEDS = (102, 103, 104, 105, 106)  # references of the exp1 protocol


def held_out_feedforward(plant, network, params, seeds=HELD_OUT_SEEDS) -> dict:
    """The network's feedforward error against the exact model
    (:func:`nacjax.feedforward.feedforward_error`) along references of the exp1
    protocol (random sinusoids, 0.1-0.25 Hz, 0.4 of each joint's range, 25 s at the
    control rate) that the training data never saw."""
    from nacjax.feedforward import feedforward_error

    refs = [
        references.random_sinusoids(
            s, np.asarray(plant.joint_range), freq_range=(0.1, 0.25), fill=0.4
        )
        for s in seeds
    ]
    ff = feedforward_error(plant, network, params, refs, 25.0, 1.0 / plant.control_dt)
    return {
        "protocol": "baxter-exp1's references, 25 s",
        "seeds": list(seeds),
        **ff,
        "ratio_max": np.max(ff["ratio"], axis=0).tolist(),
    }


def _dataset(out: Path, p, data, seed, n_traj, n_samples, resume: bool, progress: bool):
    """The data set: ``data`` loaded, or collected into ``out``; checked against ``p``."""
    if data is not None:
        ds = Dataset.load(data)
    else:
        ds = _collect_into(out, p, seed, n_traj, n_samples, resume, progress)
    ds.validate(p.joint_range)
    if ds.n_joints != p.n_joints:
        raise ValueError(f"data set has {ds.n_joints} joints, {p.path} has {p.n_joints}")
    return ds


def _say_checks(report: dict, drop, progress: bool) -> None:
    """The states left out where the arm touches itself (``drop``; the report's
    ``self_contacts`` gets their count), or a warning where they were trained on; with
    ``progress``, the held-out feedforward error."""
    touching = report["self_contacts"]
    if drop is not None:
        touching["dropped"] = int(drop.sum())
        print(
            f"train: {touching['dropped']} of {drop.size} states, in which the arm touches "
            "itself, were left out",
            file=sys.stderr,
        )
    elif touching["touching"]:
        print(
            f"train: warning: in {100 * touching['fraction']:.1f} % of the training states "
            f"the arm touches itself ({touching['touching']} of {touching['checked']} checked); "
            "the plant has no contact forces, so the network learned commands the real arm "
            "cannot follow there (--drop-self-contacts leaves those states out; a smaller "
            "excitation, --fill, visits fewer)",
            file=sys.stderr,
        )
    if progress:
        ratio = report["feedforward"]["ratio_max"]
        print(
            "feedforward error / needed correction on held-out exp1 references, worst per "
            "joint: " + ", ".join(f"{x:.2f}" for x in ratio),
            file=sys.stderr,
        )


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
    resume: bool = False,
    position_feature: bool = False,
    force: bool = False,
    drop_self_contacts: bool = False,
) -> dict:
    """Collect data (or load ``data``), train, save ``dataset.npz``, ``network/``, ``report.json``.

    Without ``network_config`` the network is the paper's for the plant's joint count,
    with ``position_feature`` as given (see :class:`~nacjax.networks.NetworkConfig`).

    Collection and training save their progress as they go (chunks of trajectories,
    then the state after every epoch); ``resume`` continues an interrupted run and
    ends with the same files as an uninterrupted one (on a finished run it returns
    the report). The output folder follows :mod:`nacjax.runs`' rules.

    ``plant`` and ``model`` may both be left out with ``data``: the plant is the one
    the data set was collected on. ``drop_self_contacts``: states in which the arm
    touches itself (the plant has no contact forces, the real arm cannot be there) are
    left out of training, validation and test.
    """
    out = Path(out)
    if plant is None and model is None and data is not None:
        plant, model = plant_of_dataset(data)
    name, p = load_target_plant(plant, model)
    tcfg = train_config or default_train_config(name)
    ncfg = network_config or NetworkConfig(n_joints=p.n_joints, position_feature=position_feature)
    settings = {
        "plant": p.path,
        "data": None if data is None else str(Path(data).absolute()),
        "seed": seed,
        "n_traj": n_traj,
        "n_samples": n_samples,
        "train_config": dataclasses.asdict(tcfg),
        "network_config": dataclasses.asdict(ncfg),
        **({"drop_self_contacts": True} if drop_self_contacts else {}),
    }
    run = _claim(out, settings, "report.json", "training", resume, force)
    if resume and (out / "report.json").exists():
        return json.loads((out / "report.json").read_text())  # nothing left to do
    t0 = time.perf_counter()
    ds = _dataset(out, p, data, seed, n_traj, n_samples, resume, progress)
    collect_s = time.perf_counter() - t0
    net = RegressorNetwork(ncfg)
    drop = self_contact_mask(p.path, ds.q) if drop_self_contacts else None
    result = train(net, ds, tcfg, progress=progress, state_path=out / STATE, drop=drop)
    report = {
        "plant": p.path,
        "collect_seconds": collect_s,
        "train_config": dataclasses.asdict(tcfg),
        "network_config": dataclasses.asdict(ncfg),
        **result.report,
        "feedforward": held_out_feedforward(p, net, result.params),
        "self_contacts": self_contacts(p.path, ds.q, mask=drop),
    }
    _say_checks(report, drop, progress)
    checkpoint.save(
        out / "network",
        ncfg,
        result.params,
        result.opt_state,
        {"train": dataclasses.asdict(tcfg), "dataset": ds.config, "report": report},
    )
    (out / STATE).unlink(missing_ok=True)
    run.finish("report.json", report, stamp=False)
    return report
