"""Checkpoints with orbax: network weights and optimizer state, config beside them.

Layout of a checkpoint folder::

    DIR/config.json   network config, training and data-set configs, report
    DIR/state/        orbax checkpoint of {"params": …, "opt_state": …}

A save writes everything into a temporary sibling folder and renames it into
place only once orbax has committed and ``config.json`` is on disk, so an
interrupted save never leaves a folder that loads. ``config.json`` lists every file
of ``state/`` with its SHA-256, and a restore checks them before orbax reads
anything: a damaged folder is one message naming the file (orbax itself, given a
folder with files missing, prints pages of asynchronous tracebacks). Nothing is
pickled.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path

import jax
import numpy as np
import optax

from nacjax.networks import NetworkConfig, NetworkParams, RegressorNetwork

FORMAT = "nacjax-network-v1"


class CheckpointError(ValueError):
    """A checkpoint that is missing, incomplete, corrupt or of another network shape."""


def _ocp():
    import orbax.checkpoint as ocp

    return ocp


def _abstract(tree):
    # restored onto this process's first device, also under jax.distributed (where
    # orbax's default placement would span every process's devices)
    # (jax 0.12 deprecates SingleDeviceSharding for make_single_device_sharding)
    device = jax.local_devices()[0]
    if hasattr(jax.sharding, "make_single_device_sharding"):
        local = jax.sharding.make_single_device_sharding(device)
    else:
        local = jax.sharding.SingleDeviceSharding(device)
    return jax.tree_util.tree_map(
        lambda x: jax.ShapeDtypeStruct(np.shape(x), np.asarray(x).dtype, sharding=local), tree
    )


def _digests(state: Path) -> dict[str, str]:
    return {
        str(f.relative_to(state)): hashlib.sha256(f.read_bytes()).hexdigest()
        for f in sorted(state.rglob("*"))
        if f.is_file()
    }


def _check_files(path: Path, saved: dict[str, str]) -> None:
    found = _digests(path / "state")
    for name, digest in saved.items():
        if name not in found:
            raise CheckpointError(f"{path} is damaged: state/{name} is missing")
        if found[name] != digest:
            raise CheckpointError(f"{path} is damaged: state/{name} is not the file saved")


def _orbax_message(err: Exception) -> str:
    # orbax appends the whole TensorStore spec to the first line
    line = str(err).splitlines()[0] if str(err) else type(err).__name__
    return line.split(" See full TensorStore details")[0].split(" [tensorstore_spec")[0][:300]


def save(
    path: str | Path,
    network_config: NetworkConfig,
    params: NetworkParams,
    opt_state=None,
    config: dict | None = None,
) -> Path:
    """Save ``params`` (and ``opt_state``) to ``path``, replacing what was there."""
    path = Path(path).absolute()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.tmp-"))
    try:
        state = {"params": params, "opt_state": opt_state if opt_state is not None else {}}
        ckptr = _ocp().StandardCheckpointer()
        ckptr.save(tmp / "state", state)
        ckptr.wait_until_finished()
        meta = {
            "format": FORMAT,
            "network": dataclasses.asdict(network_config),
            "has_opt_state": opt_state is not None,
            **(config or {}),
            "files": _digests(tmp / "state"),
        }
        with open(tmp / "config.json", "w") as f:
            json.dump(meta, f, indent=1)
            f.flush()
            os.fsync(f.fileno())
        if path.exists():
            old = path.with_name(f".{path.name}.old-{os.getpid()}")
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return path


def read_config(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_dir():
        raise CheckpointError(f"checkpoint not found: {path}")
    cfg_file = path / "config.json"
    if not cfg_file.is_file() or not (path / "state").is_dir():
        raise CheckpointError(
            f"{path} is not a complete nacjax checkpoint (config.json and state/ expected)"
        )
    try:
        cfg = json.loads(cfg_file.read_text())
    except json.JSONDecodeError as err:
        raise CheckpointError(f"{cfg_file} is corrupt: {err}") from None
    if cfg.get("format") != FORMAT:
        raise CheckpointError(f"{path} has format {cfg.get('format')!r}, expected {FORMAT!r}")
    return cfg


def restore(
    path: str | Path,
    expect: NetworkConfig | None = None,
    with_opt_state: bool = False,
    learning_rate: float = 1e-3,
):
    """Load a checkpoint: ``(network, params, config)`` or, with ``with_opt_state``,
    ``(network, params, opt_state, config)`` (Adam state for ``learning_rate``).

    Raises :class:`CheckpointError` if the folder is missing, incomplete or corrupt,
    or holds a network of another shape than ``expect``.
    """
    path = Path(path).absolute()
    cfg = read_config(path)
    try:
        net_cfg = NetworkConfig(**cfg["network"])
    except (TypeError, ValueError) as err:
        raise CheckpointError(f"{path}: bad network config: {err}") from None
    if expect is not None and expect != net_cfg:
        raise CheckpointError(f"{path} holds a network {net_cfg}, expected {expect}")
    if "files" in cfg:  # checkpoints of earlier versions have no file list
        _check_files(path, cfg["files"])
    network = RegressorNetwork(net_cfg)
    params0 = network.init(jax.random.PRNGKey(0))
    target = {"params": _abstract(params0)}
    if cfg.get("has_opt_state"):
        opt0 = optax.adam(learning_rate).init(
            {"weights": params0.regressor["weights"], "a": params0.a}
        )
        target["opt_state"] = _abstract(opt0)
    else:
        target["opt_state"] = {}
    try:
        state = _ocp().StandardCheckpointer().restore(path / "state", target)
    except Exception as err:  # orbax raises several types for a damaged folder
        raise CheckpointError(f"cannot restore {path}: {_orbax_message(err)}") from None
    params = state["params"]
    if with_opt_state:
        return network, params, state["opt_state"] if cfg.get("has_opt_state") else None, cfg
    return network, params, cfg


def is_shipped(name: str) -> bool:
    """Whether ``name`` is a network shipped with nacjax (a folder of ``assets/networks/``)."""
    from nacjax.plants import asset_path

    return "/" not in name and (asset_path("networks") / name / "network").is_dir()


def shipped_names() -> list[str]:
    """The networks shipped with nacjax, by name (the folders of ``assets/networks/``)."""
    from nacjax.plants import asset_path

    root = asset_path("networks")
    return sorted(p.parent.name for p in root.glob("*/network") if p.is_dir())


def shipped(name: str):
    """``(network, params, config)`` of a network shipped with nacjax, by name
    (:func:`shipped_names`: ``'baxter'``, ``'baxter-position'``, ``'baxter-rethink'``,
    ``'pendulum'``)."""
    from nacjax.plants import asset_path

    path = asset_path(f"networks/{name}/network")
    if not path.is_dir():
        raise CheckpointError(f"no shipped network {name!r}; shipped: {', '.join(shipped_names())}")
    return restore(path)
