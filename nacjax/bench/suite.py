"""``nacjax bench``: throughput, latency and scaling on whatever device JAX finds.

The workload is ``baxter-exp2-ideal`` (the ideal plant at 500 Hz) with its events compressed fivefold
(:data:`SHORT_EXP2`: a 25 s rollout whose payload, adaptation, collection and
two slow updates keep the paper's order), so a row costs seconds, not minutes.
Every timing: compile apart (``lower().compile()``), a warm-up call, then the
median of ``repeats`` calls with ``block_until_ready``. Baselines run in the same
process on the same machine's CPU (see :mod:`nacjax.bench.baselines`).

Writes ``<out>/<date>-<device>-bench.json``, ``.md`` and ``-throughput.png``.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import functools
import inspect
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import plants
from nacjax.experiments import BaxterExp2Ideal, get_config, program
from nacjax.experiments.program import batch_inputs
from nacjax.storage import write_text_atomic

SHORT_EXP2 = {
    "duration_s": 25.0,
    "payload_s": 5.0,
    "adapt_on_s": 10.0,
    "collect_on_s": 10.0,
    "first_update_s": 15.0,
    "slow_period_s": 5.0,
    "buffer_s": 5.0,
    "window_s": 5.0,
}
QUICK_EXP2 = {k: v / 5 for k, v in SHORT_EXP2.items()}  # --quick: 5 s rollouts, same order


def device_name() -> str:
    d = jax.devices()[0]
    if d.platform == "cpu":
        return f"cpu-{os.cpu_count()}core"
    return d.device_kind.replace(" ", "-")


def result_header(script: str, argv=None) -> dict:
    """Date, device, jax version and the command line of a benchmark script's result."""
    return {
        "date": dt.date.today().isoformat(),
        "device": device_name(),
        "jax": jax.__version__,
        "command": f"python {script} " + " ".join(sys.argv[1:] if argv is None else argv),
    }


def write_result(out: Path, name: str, result: dict, md: str) -> Path:
    """``<out>/<date>-<device>-<name>.json`` and ``.md`` (atomic); returns the stem."""
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{result['date']}-{result['device']}-{name}"
    write_text_atomic(stem.with_suffix(".json"), json.dumps(result, indent=1))
    write_text_atomic(stem.with_suffix(".md"), md)
    return stem


def time_calls(compiled, *args, repeats=3):
    """``(median_s, spread_s)`` of ``repeats`` calls of ``compiled`` after one warm-up."""
    jax.block_until_ready(compiled(*args))
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(compiled(*args))
        runs.append(time.perf_counter() - t)
    return float(np.median(runs)), float(np.max(runs) - np.min(runs))


def timed(fn, *args, repeats=3):
    """``(compile_s, median_s, spread_s, compiled)`` of a jitted ``fn`` on ``args``."""
    t = time.perf_counter()
    compiled = fn.lower(*args).compile()
    compile_s = time.perf_counter() - t
    return (compile_s, *time_calls(compiled, *args, repeats=repeats), compiled)


def random_full_buffer(capacity: int, n: int, seed: int = 0):
    """A full :class:`~nacjax.loops.slow_update.Buffer` of random samples (timing input)."""
    from nacjax.loops.buffer import buffer_init

    rng = np.random.default_rng(seed)
    draw = lambda: jnp.asarray(rng.normal(size=(capacity, n)) * 0.3, jnp.float32)  # noqa: E731
    return buffer_init(capacity, n).replace(
        theta_m=draw(), q=draw(), qd=draw(), count=jnp.int32(capacity)
    )


def n_updates(cfg) -> int:
    """Slow updates a config runs (starts before the end; one at the end never acts)."""
    return len(cfg.update_ticks())


def _config(kind: str, overrides: dict | None = None):
    """The benchmark workload: ``'learning'`` (adaptive + slow updates), ``'adaptive'``
    (no updates: system II), ``'pd'`` (the exp1 program with the PD controller)."""
    ov = {**SHORT_EXP2, **(overrides or {})}
    if kind == "pd":
        ov = {k: v for k, v in ov.items() if k in ("duration_s",)}
        return get_config("baxter-exp1-ideal", {**ov, "controller": "pd"})
    cfg = get_config("baxter-exp2-ideal", ov)
    return dataclasses.replace(cfg, online_learning=(kind == "learning"))


def _timed_batch(cfg, batch: int, repeats: int):
    """``(plant, compile_s, run_s, spread_s)`` of ``cfg``'s program on ``batch`` copies."""
    plant, _, fn = program(cfg, log="blocks" if cfg.learning else "full")
    inputs, schedule = batch_inputs([cfg] * batch)
    c, r, spread, _ = timed(fn, inputs, schedule, repeats=repeats)
    return plant, c, r, spread


def rollout_row(kind: str, batch: int, repeats: int, overrides=None) -> dict:
    cfg = _config(kind, overrides)
    plant, c, r, spread = _timed_batch(cfg, batch, repeats)
    steps = batch * cfg.n_ticks * plant.n_substeps
    return {
        "workload": kind,
        "batch": batch,
        "sim_s": cfg.duration_s,
        "control_hz": cfg.control_hz,
        "compile_s": round(c, 2),
        "run_s": r,
        "spread_s": spread,
        "env_steps_per_s": steps / r,
        "sim_s_per_wall_s": batch * cfg.duration_s / r,
    }


def baseline_rows(batch_threaded: int, workload: dict) -> list[dict]:
    from nacjax.bench.baselines import run_baseline

    cfg = _config("learning", workload)
    plant, controller, _ = program(cfg, log="blocks")
    net, params = cfg.network_and_params()
    rows = []
    warm = dataclasses.replace(  # a 1 s run with one update: compiles the update
        cfg, duration_s=1.0, collect_on_s=0.0, adapt_on_s=0.0, first_update_s=0.5, slow_period_s=0.5
    )
    for kind, batch in (("sequential", 1), ("threaded", batch_threaded)):
        run_baseline(warm, plant, net, params, batch, kind)  # warm-up: jit of the slow update
        wall, _ = run_baseline(cfg, plant, net, params, batch, kind)
        steps = batch * cfg.n_ticks * plant.n_substeps
        rows.append(
            {
                "workload": f"mujoco-c+numpy-{kind}",
                "batch": batch,
                "threads": 1 if kind == "sequential" else os.cpu_count(),
                "sim_s": cfg.duration_s,
                "run_s": wall,
                "env_steps_per_s": steps / wall,
                "sim_s_per_wall_s": batch * cfg.duration_s / wall,
            }
        )
    return rows


def slow_update_row(repeats: int) -> dict:
    """One slow update on a full 2500-sample buffer (the paper's 25 s at 100 Hz)."""
    from nacjax.loops.slow_update import slow_update

    cfg = get_config("baxter-exp2-ideal")
    net, params = cfg.network_and_params()
    online = cfg.online()
    buf = random_full_buffer(online.buffer_capacity, net.config.n_joints)
    fn = jax.jit(lambda reg, a, b, k: slow_update(net, online.update, reg, a, b, 0.01, k))
    c, r, spread, _ = timed(
        fn, params.regressor, params.a, buf, jax.random.PRNGKey(0), repeats=repeats
    )
    return {
        "what": "slow update, 2500-sample buffer",
        "steps": online.update.steps,
        "batch_size": online.update.batch_size,
        "compile_s": round(c, 2),
        "run_s": r,
        "spread_s": spread,
    }


def training_epoch_row() -> dict:
    """Offline training time per epoch on a data set of the paper's size (30 × 2500)."""
    from nacjax.networks import NetworkConfig, RegressorNetwork
    from nacjax.training import Dataset, TrainConfig, train

    rng = np.random.default_rng(0)
    n_traj, T, n = 30, 2500, 7
    t = np.arange(T) * 0.01
    q = 0.3 * np.sin(2 * np.pi * rng.uniform(0.05, 0.3, (n_traj, 1, n)) * t[None, :, None])
    ds = Dataset(
        theta_m=(q * 1.05).astype(np.float32),
        q=q.astype(np.float32),
        qd=np.gradient(q, 0.01, axis=1).astype(np.float32),
        qdd=np.gradient(np.gradient(q, 0.01, axis=1), 0.01, axis=1).astype(np.float32),
        dt=0.01,
        config={"synthetic": True},
    )
    rows = {}
    for epochs in (1, 3):
        t0 = time.perf_counter()
        train(
            RegressorNetwork(NetworkConfig(n_joints=n)),
            ds,
            TrainConfig(epochs=epochs),
            progress=False,
        )
        rows[epochs] = time.perf_counter() - t0
    return {
        "what": "offline training, 30 x 2500 samples, Baxter network",
        "s_per_epoch": (rows[3] - rows[1]) / 2,
        "first_epoch_with_compile_s": rows[1],
    }


def _cost(fn, *args):
    """``(flops, bytes)`` of one call from XLA's cost analysis (a loop body counts once)."""
    c = jax.jit(fn).lower(*args).compile().cost_analysis()
    c = c[0] if isinstance(c, list) else c
    return float(c.get("flops", float("nan"))), float(c.get("bytes accessed", float("nan")))


def _update_cost(cfg, net, params) -> tuple[float, float]:
    """``(flops, bytes)`` of one slow update: the loop-free part (the buffer fits before
    and after, the spline) plus ``steps`` times one gradient of the batch loss (the
    steps are a loop body, which the cost analysis would count once; costing the update
    with 1 step minus 0 steps would also count the extra buffer fit once per step)."""
    from nacjax.loops.slow_update import slow_update

    online = cfg.online()
    n = net.config.n_joints
    buf = random_full_buffer(online.buffer_capacity, n)
    no_steps = dataclasses.replace(online.update, steps=0)
    key = jax.random.PRNGKey(0)
    f0, b0 = _cost(
        lambda r, a, b: slow_update(net, no_steps, r, a, b, 0.01, key),
        params.regressor,
        params.a,
        buf,
    )
    x = jnp.zeros((online.update.batch_size, 4, n))
    y = jnp.zeros((online.update.batch_size, n))
    stats = params.regressor["stats"]

    def loss(w, a, x, y):
        p = {"weights": w, "stats": stats}
        pred = jax.vmap(lambda xi: net.sample_regressor(p, xi[1], xi[0], xi[3]) @ a)(x)
        return jnp.mean(jnp.square(pred - y))

    fs, bs = _cost(jax.grad(loss), params.regressor["weights"], params.a, x, y)
    return f0 + online.update.steps * fs, b0 + online.update.steps * bs


def floor_row() -> dict:
    """FLOPs and bytes of one Baxter env-step from XLA's cost analysis: one ``mjx.step``
    plus one controller step (network, adaptation, saturation) spread over the tick's
    physics substeps, plus the workload's slow updates spread over its env-steps."""
    from nacjax._mjx import mjx
    from nacjax.plants import reset

    cfg = _config("adaptive")
    plant, controller, _ = program(cfg, log="blocks")
    inputs, _ = batch_inputs([cfg])
    one = jax.tree_util.tree_map(lambda x: x[0], inputs)
    data = reset(plant, one.q0).data
    ctrl_state = controller.init(one.net.a, one.q0)
    ref = one.reference(jnp.float32(0.0))

    f_phys, b_phys = _cost(lambda d: mjx.step(plant.model, d), data)
    f_ctrl, b_ctrl = _cost(
        lambda st, q, qd: controller.step(one.gains, one.net.regressor, st, q, qd, ref, True)[0],
        ctrl_state,
        one.q0,
        jnp.zeros_like(one.q0),
    )
    learn = _config("learning")
    net, params = learn.network_and_params()
    f_upd, b_upd = _update_cost(learn, net, params)
    n = plant.n_substeps
    env_steps = learn.n_ticks * n
    k = n_updates(learn)
    fast_f, fast_b = f_phys + f_ctrl / n, b_phys + b_ctrl / n
    upd_f, upd_b = k * f_upd / env_steps, k * b_upd / env_steps
    return {
        "flops_per_env_step": fast_f + upd_f,
        "bytes_per_env_step": fast_b + upd_b,
        "fast_loop_flops_per_env_step": fast_f,
        "fast_loop_bytes_per_env_step": fast_b,
        "update_flops_per_env_step": upd_f,
        "update_bytes_per_env_step": upd_b,
        "physics_flops": f_phys,
        "controller_flops_per_tick": f_ctrl,
        "flops_per_update": f_upd,
        "n_updates": k,
        "note": "one mjx.step + one controller step / substeps + the workload's slow "
        "updates / its env-steps (XLA cost analysis of one rollout; an update counted as its "
        "loop-free part plus steps x one Adam step); bytes are XLA's bytes accessed, an "
        "upper bound on the traffic a fused batch needs",
    }


def ceilings() -> dict:
    """Measured ceilings: a large float32 matmul (FLOP/s) and a copy (bytes/s)."""
    n = 4096 if jax.devices()[0].platform != "cpu" else 1024
    a = jnp.ones((n, n), jnp.float32)
    mm = jax.jit(lambda x: x @ x)
    _, r, _, _ = timed(mm, a, repeats=5)
    big = jnp.ones((64 * 2**20,), jnp.float32)
    cp = jax.jit(lambda x: x * 1.0001)
    _, rc, _, _ = timed(cp, big, repeats=5)
    return {"matmul_flops_per_s": 2 * n**3 / r, "copy_bytes_per_s": 2 * big.size * 4 / rc}


CHAIN_LINK = """
<body name="l{i}" pos="0 0 {z}">
  <joint name="j{i}" type="hinge" axis="{axis}" range="-1.5 1.5" damping="0.5"/>
  <geom type="capsule" fromto="0 0 0 0 0 -0.25" size="0.03" mass="{mass}"/>
  {inner}
</body>"""


def chain_mjcf(n: int) -> str:
    """An ``n``-link serial arm (alternating joint axes, position actuators as the
    springs, a payload body at the tip): the same links for every ``n``, so cost can
    be compared across joint counts."""
    inner = '<body name="payload" pos="0 0 -0.25"/>'
    for i in reversed(range(n)):
        axis = "0 1 0" if i % 2 == 0 else "1 0 0"
        z = 0 if i == 0 else -0.25
        inner = CHAIN_LINK.format(i=i, z=z, axis=axis, mass=1.0 / (1 + i), inner=inner)
    acts = "".join(f'<position joint="j{i}" kp="{200.0 / (1 + i):g}"/>' for i in range(n))
    return (
        f'<mujoco model="chain{n}"><compiler angle="radian"/><option timestep="0.001"/>'
        f"<worldbody>{inner}</worldbody><actuator>{acts}</actuator></mujoco>"
    )


@functools.lru_cache(maxsize=8)
def _chain_file(n: int) -> str:
    path = Path(tempfile.gettempdir()) / f"nacjax-chain{n}.xml"
    path.write_text(chain_mjcf(n))
    return str(path)


@functools.lru_cache(maxsize=8)
def _untrained(n_joints: int, n_features: int):
    """A randomly initialised network (the cost does not depend on training)."""
    from nacjax.networks import NetworkConfig, RegressorNetwork

    net = RegressorNetwork(NetworkConfig(n_joints=n_joints, n_features=n_features))
    return net, net.init(jax.random.PRNGKey(0), a_scale=0.01)


@dataclasses.dataclass(frozen=True)
class ScalingArm(BaxterExp2Ideal):
    """The benchmark workload on another arm or network width: ``chain`` links
    (0: Baxter) and an untrained network with ``n_features`` columns of ``Y``."""

    name: ClassVar[str] = "bench-scaling"
    chain: int = 0
    n_features: int = 200
    lam: tuple[float, ...] = (5.0,)
    ks: tuple[float, ...] = (0.02,)

    def make_plant(self):
        if self.chain == 0:
            return super().make_plant()
        return plants.load_plant(_chain_file(self.chain), control_dt=1.0 / self.control_hz)

    def network_and_params(self):
        n = self.chain or 7
        return _untrained(n, self.n_features)


SCALING_RUN = {
    "duration_s": 5.0,
    "payload_s": 1.0,
    "adapt_on_s": 1.0,
    "collect_on_s": 1.0,
    "first_update_s": 2.0,
    "slow_period_s": 1.0,
    "buffer_s": 1.0,
    "window_s": 1.0,
}


def _scaling_row(cfg, batch: int, repeats: int) -> dict:
    plant, c, r, _ = _timed_batch(cfg, batch, repeats)
    return {
        "joints": plant.n_joints,
        "n_features": cfg.n_features if isinstance(cfg, ScalingArm) else 200,
        "batch": batch,
        "sim_s": cfg.duration_s,
        "compile_s": round(c, 2),
        "run_s": r,
        "ticks_per_s": batch * cfg.n_ticks / r,
        "env_steps_per_s": batch * cfg.n_ticks * plant.n_substeps / r,
    }


def scaling_rows(repeats: int, on_gpu: bool):
    """How the cost grows with the horizon, the number of joints (a chain of 1, 3, 7
    identical links) and the regressor width N (Baxter, untrained networks); adaptive
    control with slow updates, one batch size. Batch size: the ``rollouts`` table.
    Yields ``(table, row)`` as each row is measured."""
    b = 256 if on_gpu else 4
    for d in (5.0, 25.0):
        ov = {k: v * d / 5.0 for k, v in SCALING_RUN.items()}
        yield "horizon", _scaling_row(_config("learning", ov), b, repeats)
    for n in (1, 3, 7):
        yield "joints", _scaling_row(ScalingArm(chain=n, **SCALING_RUN), b, repeats)
    for width in (50, 100, 200, 400):
        yield "n_features", _scaling_row(ScalingArm(n_features=width, **SCALING_RUN), b, repeats)


def _sections(batches, repeats, baseline_batch, quick, on_gpu):
    """``(name, thunk)`` in priority order: a run cut short keeps the first ones.
    ``quick``: 5 s rollouts, no other controllers, no floor, no scaling tables."""
    work = QUICK_EXP2 if quick else SHORT_EXP2
    out = [("rollouts", lambda: (_safe_row("learning", b, repeats, work) for b in batches))]
    out.append(("baselines", lambda: baseline_rows(baseline_batch, work)))
    out.append(("slow_update", lambda: slow_update_row(repeats)))
    if not quick:
        out.append(("floor", floor_row))
    out.append(("ceilings", ceilings))
    if not quick:
        others = batches[:: max(1, len(batches) // 2)]
        out.append(
            (
                "rollouts_other",
                lambda: (
                    _safe_row(k, b, repeats, work) for k in ("adaptive", "pd") for b in others
                ),
            )
        )
    out.append(("training", training_epoch_row))
    if not quick:
        out.append(("scaling", lambda: scaling_rows(repeats, on_gpu)))
    return out


def _safe_row(kind, b, repeats, workload):
    try:
        row = rollout_row(kind, b, repeats, workload)
    except Exception as err:  # out of memory at the largest batches
        row = {"workload": kind, "batch": b, "error": str(err).splitlines()[0][:200]}
    return row


def _derived(result):
    ok = [r for r in result.get("rollouts", []) if r.get("workload") == "learning" and "run_s" in r]
    if not ok or not result.get("baselines"):
        return
    best = max(ok, key=lambda r: r["env_steps_per_s"])
    base = {r["workload"]: r for r in result["baselines"]}
    result["ratios"] = {
        f"nacjax learning @{best['batch']} / {k}": best["env_steps_per_s"] / v["env_steps_per_s"]
        for k, v in base.items()
    }
    one = next((r for r in ok if r["batch"] == 1), None)
    if one:
        seq = base["mujoco-c+numpy-sequential"]
        result["ratios"]["one rollout: nacjax time / sequential time"] = (
            seq["env_steps_per_s"] / one["env_steps_per_s"]
        )
    if "floor" in result and "ceilings" in result:
        f, c = result["floor"], result["ceilings"]
        f["achieved_flops_fraction"] = (
            f["flops_per_env_step"] * best["env_steps_per_s"] / c["matmul_flops_per_s"]
        )
        f["achieved_bytes_fraction"] = (
            f["bytes_per_env_step"] * best["env_steps_per_s"] / c["copy_bytes_per_s"]
        )


def run_bench(
    out: Path,
    batches=None,
    repeats: int = 3,
    baseline_batch: int | None = None,
    quick: bool = False,
    sections: list[str] | None = None,
) -> dict:
    """Run every section (or only ``sections``), rewriting the result files after each (a run cut short keeps
    what it measured)."""
    on_gpu = jax.devices()[0].platform != "cpu"
    if batches is None:
        batches = [1, 16, 256, 4096, 16384] if on_gpu else [1, 16]
        if quick:
            batches = [1, 256] if on_gpu else [1]
    result = {
        "date": dt.date.today().isoformat(),
        "device": device_name(),
        "backend": jax.default_backend(),
        "jax": jax.__version__,
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "workload": {
            "scenario": "baxter-exp2-ideal",
            "overrides": QUICK_EXP2 if quick else SHORT_EXP2,
        },
        "command": "nacjax bench"
        + (" --quick" if quick else "")
        + f" --batches {' '.join(map(str, batches))} --repeats {repeats}"
        + (f" --baseline-batch {baseline_batch}" if baseline_batch else "")
        + (f" --sections {' '.join(sections)}" if sections else ""),
        "rollouts": [],
        "baselines": [],
    }
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{result['date']}-{result['device']}-bench"
    for name, thunk in _sections(
        batches, repeats, baseline_batch or os.cpu_count() * 4, quick, on_gpu
    ):
        if sections and name not in sections:
            continue
        t0 = time.perf_counter()
        try:
            value = thunk()
            if inspect.isgenerator(value):  # row by row, each one saved as it comes
                for item in value:
                    _add_row(result, name, item)
                    _write(result, stem)
            else:
                result[name] = value
        except Exception as err:  # one failing section leaves the others' numbers
            result.setdefault("errors", {})[name] = f"{type(err).__name__}: {err}"[:300]
            print(f"[bench] {name} failed: {err}", flush=True)
            continue
        result.setdefault("section_wall_s", {})[name] = time.perf_counter() - t0
        _write(result, stem)
        print(f"[bench] {name} done in {time.perf_counter() - t0:.0f} s", flush=True)
    return result


def _add_row(result: dict, section: str, item) -> None:
    if section in ("rollouts", "rollouts_other"):
        result["rollouts"].append(item)
    elif section == "scaling":
        table, row = item
        result.setdefault("scaling", {}).setdefault(table, []).append(row)
    else:
        result.setdefault(section, []).append(item)
    print(json.dumps(item), flush=True)


def _write(result: dict, stem: Path) -> None:
    """Rewrite the JSON, Markdown and plot (whole files: a run cut short keeps them)."""
    _derived(result)
    write_text_atomic(stem.with_suffix(".json"), json.dumps(result, indent=1))
    write_text_atomic(stem.with_suffix(".md"), markdown(result))
    if result["rollouts"]:
        _plot(stem.with_name(stem.name + "-throughput.png"), result)
    if result.get("scaling"):
        from nacjax.plotting import scaling_figure

        scaling_figure(
            stem.with_name(stem.name + "-scaling.png"),
            result["scaling"],
            f"Cost of adaptive control with slow updates, {result['device']}",
        )


def markdown(r: dict) -> str:
    lines = [
        f"# nacjax bench — {r['device']} — {r['date']}",
        "",
        f"jax {r['jax']}, {r['cpu_count']} CPU cores. Workload: baxter-exp2-ideal compressed to "
        f"{r['workload']['overrides']['duration_s']:g} s rollouts (payload, adaptation, two "
        "slow updates), 500 Hz control, 1 kHz physics.",
        "",
        "| workload | batch | compile s | run s | env-steps/s | sim-s / wall-s |",
        "|---|---|---|---|---|---|",
    ]
    for x in r["rollouts"] + r["baselines"]:
        if "run_s" not in x:
            lines.append(f"| {x['workload']} | {x['batch']} | | {x.get('error', '')} | | |")
            continue
        lines.append(
            f"| {x['workload']} | {x['batch']} | {x.get('compile_s', '')} | {x['run_s']:.3f} | "
            f"{x['env_steps_per_s']:.3g} | {x['sim_s_per_wall_s']:.3g} |"
        )
    if "ratios" in r:
        lines += ["", "Ratios:", ""] + [f"- {k}: {v:.3g}" for k, v in r["ratios"].items()]
    lines.append("")
    if "slow_update" in r:
        su = r["slow_update"]
        lines.append(
            f"Slow update (2500 samples, {su['steps']} Adam steps of {su['batch_size']}): "
            f"{su['run_s'] * 1e3:.1f} ms (compile {su['compile_s']} s)"
        )
    if "training" in r:
        lines.append(
            f"Offline training: {r['training']['s_per_epoch']:.2f} s per epoch (30 × 2500 samples)"
        )
    if "floor" in r:
        fl = r["floor"]
        text = (
            f"Floor: {fl['flops_per_env_step']:.3g} FLOP and {fl['bytes_per_env_step']:.3g} "
            f"bytes per env-step (XLA cost analysis), of which the slow updates "
            f"{fl.get('update_flops_per_env_step', float('nan')):.3g} FLOP (one update "
            f"{fl.get('flops_per_update', float('nan')):.3g} FLOP)"
        )
        if "achieved_flops_fraction" in fl:
            ce = r["ceilings"]
            text += (
                f"; ceilings {ce['matmul_flops_per_s']:.3g} FLOP/s (matmul), "
                f"{ce['copy_bytes_per_s']:.3g} B/s (copy); achieved "
                f"{fl['achieved_flops_fraction']:.2%} of the FLOP ceiling, "
                f"{fl['achieved_bytes_fraction']:.2%} of the bandwidth"
            )
        lines.append(text)
    if "scaling" in r:
        sc = r["scaling"]
        for key, title in (
            ("horizon", "horizon (sim s)"),
            ("joints", "joints (chain of links)"),
            ("n_features", "N (Baxter, regressor width)"),
        ):
            col = {"horizon": "sim_s", "joints": "joints", "n_features": "n_features"}[key]
            lines += [
                "",
                f"| {title} | batch | compile s | run s | control ticks/s | env-steps/s |",
                "|---|---|---|---|---|---|",
            ]
            lines += [
                f"| {x[col]:g} | {x['batch']} | {x['compile_s']} | {x['run_s']:.3f} | "
                f"{x['ticks_per_s']:.3g} | {x['env_steps_per_s']:.3g} |"
                for x in sc.get(key, [])
            ]
    return "\n".join(lines) + "\n"


def _plot(path: Path, r: dict):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4))
    for kind in ("learning", "adaptive", "pd"):
        rows = [x for x in r["rollouts"] if x["workload"] == kind and "run_s" in x]
        if rows:
            ax.plot(
                [x["batch"] for x in rows],
                [x["env_steps_per_s"] for x in rows],
                "o-",
                label=f"nacjax {kind}",
            )
    for x in r["baselines"]:
        ax.axhline(
            x["env_steps_per_s"],
            ls="--",
            lw=0.8,
            label=f"{x['workload']} (batch {x['batch']})",
            color="gray" if "sequential" in x["workload"] else "k",
        )
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("batch (rollouts)")
    ax.set_ylabel("env-steps/s (physics steps)")
    ax.set_title(f"Throughput, {r['device']}", fontsize=10)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
