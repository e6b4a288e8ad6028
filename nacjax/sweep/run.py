"""Running a sweep: chunks of grid points under ``vmap``, sharded over devices and
hosts, each finished chunk saved (``--resume``), a lock against a second sweep."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
import time
from pathlib import Path

import jax
import numpy as np

from nacjax import runs
from nacjax.metrics import block_window_frobenius
from nacjax.progress import live, quiet
from nacjax.scenario.common import ConfigError
from nacjax.scenario.fields import config_dict
from nacjax.scenario.program import batch_inputs, group_by_static, program
from nacjax.scenario.run import get_config
from nacjax.stopping import cleanup
from nacjax.storage import write_json
from nacjax.sweep.grid import SweepError, grid_points, load_grid, point_config
from nacjax.sweep.results import write_figures, write_results


def _mesh():
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    devices = np.array(jax.local_devices())
    mesh = Mesh(devices, ("batch",))
    return len(devices), NamedSharding(mesh, PartitionSpec("batch"))


def _run_chunk(configs, sharding, windows, progress=False):
    """Window metrics of a chunk of configs that share one program; ``progress``: the
    program prints the simulated time reached."""
    with live() if progress else quiet():
        plant, _, fn = program(configs[0], log="blocks")
    inputs, schedule = batch_inputs(configs)
    inputs, schedule = jax.device_put((inputs, schedule), sharding)
    _, blocks, updates = fn(inputs, schedule)
    blocks = jax.tree_util.tree_map(np.asarray, blocks)
    updates = jax.tree_util.tree_map(np.asarray, updates)
    base = configs[0]
    rows = []
    for i, cfg in enumerate(configs):
        frob = block_window_frobenius(blocks.e_sq[i], base.schedule.block_s, windows)
        finite = bool(np.all(blocks.finite[i]))
        e_max = float(np.max(blocks.e_abs_max[i]))
        due = updates.due[i]
        rows.append(
            {
                "frobenius": frob,
                "max_abs_error": e_max,
                "a_norm_end": float(blocks.a_norm[i, -1]),
                "n_updates": int(due.sum()),
                "n_accepted": int((updates.accepted[i] & due).sum()),
                "diverged": (not finite)
                or (not math.isfinite(e_max))
                or e_max > cfg.run.divergence_bound,
            }
        )
    return rows


def _chunks(indices, size):
    return [indices[i : i + size] for i in range(0, len(indices), size)]


def _holder(lock: Path) -> int | None:
    """The pid that holds ``lock`` if that process is still running, else ``None``."""
    try:
        pid = int(lock.read_text().strip())
        os.kill(pid, 0)
    except ProcessLookupError:
        return None  # its sweep was killed: the lock is stale
    except (OSError, ValueError):
        return -1  # unreadable, or a process we may not signal: treat as held
    return pid


@contextlib.contextmanager
def _lock(out: Path):
    """One sweep per output folder: a lock file holding the pid; a lock left by a
    killed sweep (its pid no longer running on this machine) is taken over."""
    lock = out / ".lock"
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            break
        except FileExistsError:
            if _holder(lock) is not None:
                raise SweepError(
                    f"{out} is in use by another sweep (remove {lock} if that sweep is no "
                    "longer running)"
                ) from None
            lock.unlink(missing_ok=True)
    else:
        raise SweepError(f"cannot take the lock {lock}")
    try:
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        with cleanup(lambda: lock.unlink(missing_ok=True)):  # a Ctrl-C removes it too
            yield
    finally:
        lock.unlink(missing_ok=True)


def _fingerprint(scenario, base, grid, chunk) -> str:
    blob = json.dumps(
        {"scenario": scenario, "base": config_dict(base), "grid": grid, "chunk": chunk},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _distributed_setup(args: dict | None):
    if not args:
        return 0, 1
    with contextlib.suppress(AttributeError, ValueError):
        jax.config.update("jax_cpu_collectives_implementation", "gloo")
    kw = {k: v for k, v in args.items() if v is not None}
    if not jax.distributed.is_initialized():
        jax.distributed.initialize(**kw)
    return jax.process_index(), jax.process_count()


def _gather_rows(rows_by_chunk: dict[int, list], pid: int, nproc: int):
    """Every process's chunk rows, on every process (rows travel as JSON bytes)."""
    if nproc == 1:
        return rows_by_chunk
    from jax.experimental import multihost_utils

    blob = json.dumps({str(k): v for k, v in rows_by_chunk.items()}).encode()
    size = multihost_utils.process_allgather(np.asarray([len(blob)], np.int64))
    buf = np.zeros(int(size.max()), np.uint8)
    buf[: len(blob)] = np.frombuffer(blob, np.uint8)
    allb = multihost_utils.process_allgather(buf)
    merged = {}
    for p in range(nproc):
        part = bytes(allb[p][: int(size[p][0])]).decode()
        merged.update({int(k): v for k, v in json.loads(part).items()})
    return merged


# grid points per batch and device, when not given, by backend (others: the
# accelerator's). On a CPU a larger batch gains nothing and a chunk is what --resume
# keeps; an accelerator runs a thousand rollouts in about the time of one
CHUNK = {"cpu": 64, "accelerator": 1024}


# a sweep's output folder (nacjax.runs): finished with summary.json, its chunks kept
_RUN = {"what": "sweep", "finished": "summary.json", "partial": ("chunks",)}


def run_sweep(
    scenario: str,
    grid,
    out,
    chunk: int | None = None,
    base_overrides: dict | None = None,
    resume: bool = False,
    progress: bool = True,
    distributed: dict | None = None,
    heatmap: tuple[str, str] | None = None,
    model: str | Path | None = None,
    network: str | Path | None = None,
    force: bool = False,
) -> dict:
    """Run the sweep and write ``results.csv``, ``results.json``, ``summary.json`` and figures.

    ``model``, ``network``: the scenario on an MJCF of your own with its network (as
    ``nacjax experiment --model --network``). The output folder follows
    :mod:`nacjax.runs`' rules: ``resume`` finishes the same sweep where it stopped (its
    saved chunks), ``force`` replaces another. ``chunk``: grid points per batch (default
    :data:`CHUNK` per device: 64 on a CPU, 1024 on an accelerator)."""
    t0 = time.perf_counter()
    grid = load_grid(grid, scenario)
    if not (chunk is None or isinstance(chunk, int) and chunk >= 1):
        raise SweepError(f"chunk must be an integer >= 1, got {chunk!r}")
    base = get_config(scenario, base_overrides, model=model, network=network)
    points = grid_points(grid)
    configs = _point_configs(base, points)
    pid, nproc = _distributed_setup(distributed)  # before anything starts JAX's backend
    _prepare(base, configs)
    n_dev, sharding = _mesh()
    if chunk is None:
        chunk = CHUNK.get(jax.default_backend(), CHUNK["accelerator"]) * n_dev
    size = int(math.ceil(chunk / n_dev) * n_dev)  # every device gets the same share
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    fp = _fingerprint(scenario, base, grid, size)
    with _lock(out) if pid == 0 else contextlib.nullcontext():
        if pid == 0:
            settings = {"scenario": scenario, "grid": grid, "base": config_dict(base)}
            settings = {"fingerprint": fp, **settings, "chunk": size}
            runs.start(out, settings, **_RUN, resume=resume, force=force)
        groups = group_by_static(configs)
        plan = _plan(groups, size)
        mine = [(cid, idx) for cid, idx in plan if cid % nproc == pid]
        # a sweep of one chunk shows the simulated time reached instead of a bar that
        # stays at 0 until the end (one device: a sharded program would print per device)
        in_chunk = progress and pid == 0 and len(mine) == 1 and n_dev == 1
        bar = _progress(len(mine), progress and pid == 0 and not in_chunk)
        run_chunk = functools.partial(
            _run_chunk,
            sharding=sharding,
            windows=base.windows(),  # the base's windows for every point: one set of columns
            progress=in_chunk,
        )
        done, ran = _run_chunks(mine, configs, size, out / "chunks", fp, run_chunk, bar)
        done = _gather_rows(done, pid, nproc)
        if pid != 0:
            return {}
        rows = [None] * len(points)
        for cid, idx in plan:
            for i, r in zip(idx, done[cid], strict=True):
                rows[i] = r
        summary = write_results(
            out, scenario, base, grid, points, configs, rows, len(groups), time.perf_counter() - t0
        )
        summary.update(chunks_run=ran, chunk_size=size, devices=n_dev, processes=nproc)
        write_json(out / "summary.json", summary)
        write_figures(out, base, grid, points, rows, heatmap)
        return summary


def _point_configs(base, points) -> list:
    """The config of every grid point (``base`` with the point's values)."""
    try:
        return [point_config(base, p) for p in points]
    except ConfigError as err:
        raise SweepError(f"a grid point is not a valid config: {err}") from None


def _prepare(base, configs) -> None:
    """The checks before a run, and every network of the grid loaded: checkpoint
    restores are collective under jax.distributed, so every process loads them here,
    in the same order, before splitting the work."""
    base.preflight()
    for cfg in {c.controller.network: c for c in configs}.values():
        cfg.network_and_params()


def _plan(groups: dict, size: int) -> list:
    """``(chunk id, indices)`` of every chunk: each group of configs that share one
    program in chunks of ``size`` grid points."""
    plan = []
    for idx in groups.values():
        for c in _chunks(idx, size):
            plan.append((len(plan), c))
    return plan


def _run_chunks(mine, configs, size: int, chunk_dir: Path, fp: str, run_chunk, bar):
    """``(rows by chunk id, chunks run)``: the chunks ``mine``, each read back from
    ``chunk_dir`` where this sweep saved it (``fp``) or run (padded to ``size`` points
    with the chunk's last) and saved."""
    chunk_dir.mkdir(exist_ok=True)
    done: dict[int, list] = {}
    ran = 0
    for cid, idx in mine:
        path = chunk_dir / f"chunk-{cid:05d}.json"
        if path.exists():
            try:
                saved = json.loads(path.read_text())
                if saved.get("fingerprint") == fp and saved.get("indices") == idx:
                    done[cid] = saved["rows"]
                    bar.update(1)
                    continue
            except (json.JSONDecodeError, KeyError):
                pass  # a damaged chunk file is recomputed
        padded = idx + [idx[-1]] * (size - len(idx))
        rows = run_chunk([configs[i] for i in padded])[: len(idx)]
        write_json(path, {"fingerprint": fp, "indices": idx, "rows": rows})
        done[cid] = rows
        ran += 1
        bar.update(1)
    bar.close()
    return done, ran


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(total, on):
    if not on:
        return _NoBar()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc="sweep chunks", unit="chunk")
