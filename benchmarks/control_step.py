"""Benchmark: one control step on the CPU, as a real-time loop would call it.

One step is the neural adaptive controller for the 7-DOF arm (network forward at
``(θ̇_r, θ, θ̇, θ̈_r)``, ``θ_m = Y â − K_s s − k sgn(s)``, saturation) and one Euler
step of the paper's adaptation law ``â ← â − Δt P Yᵀ s``. It is timed three ways,
in the same process, on one CPU core:

* ``nacjax jit, weights as arguments``: the jitted controller ``step``, called
  with the state and measurement as arrays and the regressor weights as arguments
  (so a slow update can swap them without recompiling);
* ``nacjax jit, weights baked in``: the same with the weights as compile-time
  constants (a slow update then needs a recompile, ~1 s, off the control thread);
* ``numpy``: the same arithmetic written in NumPy (float32), the reference
  implementation a user would write by hand;

and checks that both give the same command. Median and spread (5th-95th
percentile) of µs per call over many calls.

    python benchmarks/control_step.py [--calls 5000]

Writes ``benchmarks/results/<date>-<device>-control_step.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import sys
import time
from pathlib import Path

# One core, as a real-time loop would be pinned: without pinning, XLA's dispatch and
# compute threads hand work across cores and each call pays ~60 µs of wake-ups.
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

import jax
import jax.numpy as jnp
import numpy as np

import nacjax
from nacjax import controllers, networks

ROOT = Path(__file__).resolve().parents[1]

jax.config.update("jax_platforms", "cpu")
# Synchronous dispatch: a control loop waits for every result anyway.
jax.config.update("jax_cpu_enable_async_dispatch", False)


def numpy_step(
    w,
    stats_mean,
    stats_std,
    a_hat,
    last,
    q,
    qd,
    qdes,
    qdes_d,
    qdes_dd,
    lam,
    ks,
    k,
    P,
    dt,
    lo,
    hi,
    step,
):
    """The same control step in NumPy (float32), tanh activations."""
    e, edot = q - qdes, qd - qdes_d
    s = edot + lam * e
    qd_r, qdd_r = qdes_d - lam * e, qdes_dd - lam * edot

    def regressor(v1, v2):
        x = (np.stack([v1, q, v2, qdd_r]) - stats_mean) / stats_std
        h = np.tanh(np.concatenate([x[1], x[2]]) @ w["fc1"]["kernel"] + w["fc1"]["bias"])
        h = np.tanh(h @ w["fc2"]["kernel"] + w["fc2"]["bias"])
        h = h @ w["fc3"]["kernel"] + w["fc3"]["bias"]
        ch = np.stack([h, x[0], x[3]], axis=-1)
        ch = np.tanh(ch @ w["conv1"]["kernel"] + w["conv1"]["bias"])
        return np.tanh(ch @ w["conv2"]["kernel"] + w["conv2"]["bias"])

    # the network is symmetric in its two velocity slots (NetworkConfig.symmetric_velocity)
    Y = 0.5 * (regressor(qd_r, qd) + regressor(qd, qd_r))
    cmd = Y @ a_hat - ks * s - k * np.sign(s)
    cmd = np.clip(cmd, np.maximum(lo, last - step), np.minimum(hi, last + step))
    a_new = a_hat - dt * P * (Y.T @ s)
    return cmd, a_new


def percentiles(ts):
    ts = np.asarray(ts) * 1e6
    return {
        "median_us": float(np.median(ts)),
        "p5_us": float(np.percentile(ts, 5)),
        "p95_us": float(np.percentile(ts, 95)),
        "calls": int(ts.size),
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=5000)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    args = ap.parse_args(argv)

    n, dt_ctrl = 7, 0.01
    net = networks.RegressorNetwork(networks.NetworkConfig(n_joints=n))
    params = net.init(jax.random.PRNGKey(0))
    lim = controllers.CommandLimits(
        lower=jnp.full(n, -30.0), upper=jnp.full(n, 30.0), max_step=jnp.full(n, 10.0)
    )
    ctrl = controllers.make_controller(net, limits=lim, dt=dt_ctrl)
    gains = controllers.default_gains(
        n, lam=[3, 6, 3, 20, 10, 10, 10], ks=[0.1, 0.01, 0.01, 0.1, 0.01, 0.01, 0.01], k=0.01
    )
    rng = np.random.default_rng(0)
    q, qd, qdes, qdes_d, qdes_dd = (rng.normal(0, 0.3, n).astype(np.float32) for _ in range(5))
    state = ctrl.init(params.a, jnp.asarray(q))

    def step(regressor, a_hat, adapt_state, last, q, qd, qdes, qdes_d, qdes_dd):
        st = controllers.ControllerState(a_hat=a_hat, adapt_state=adapt_state, last_command=last)
        ref = controllers.Reference(q=qdes, qd=qdes_d, qdd=qdes_dd)
        theta_m, new, _ = ctrl.step(gains, regressor, st, q, qd, ref, True)
        return theta_m, new.a_hat, new.adapt_state, new.last_command

    dev = [jnp.asarray(x) for x in (q, qd, qdes, qdes_d, qdes_dd)]
    t0 = time.perf_counter()
    stepper = nacjax.jit(step)
    stepper(params.regressor, state.a_hat, state.adapt_state, state.last_command, *dev)
    compile_s = time.perf_counter() - t0

    def time_calls(fn, with_weights, inputs=dev):
        a_hat, adapt_state, last = state.a_hat, state.adapt_state, state.last_command
        head = (params.regressor,) if with_weights else ()
        jax.block_until_ready(fn(*head, a_hat, adapt_state, last, *inputs))
        ts = []
        for _ in range(args.calls):
            t = time.perf_counter()
            theta_m, a_hat, adapt_state, last = fn(*head, a_hat, adapt_state, last, *inputs)
            theta_m.block_until_ready()
            ts.append(time.perf_counter() - t)
        return percentiles(ts)

    jit_stats = time_calls(stepper, True)
    baked = nacjax.jit(lambda *a: step(params.regressor, *a))
    baked_stats = time_calls(baked, False)
    # as a robot's loop calls it: the measurement and reference arrive as NumPy arrays
    baked_host_stats = time_calls(baked, False, (q, qd, qdes, qdes_d, qdes_dd))
    compiled = stepper

    # the real-time call path: weights and gains compiled in, the state one device
    # vector, the measurement and reference one NumPy vector per call
    rt = controllers.RealtimeStep(ctrl, gains, params.regressor, state)
    host = (q, qd, qdes, qdes_d, qdes_dd)
    rt_first = np.asarray(controllers.RealtimeStep(ctrl, gains, params.regressor, state)(*host))
    rt(*host).block_until_ready()
    ts = []
    for _ in range(args.calls):
        t = time.perf_counter()
        rt(*host).block_until_ready()
        ts.append(time.perf_counter() - t)
    rt_stats = percentiles(ts)

    # the floor of any jitted call on this machine: a trivial program (x + 1) on one
    # NumPy vector of the same size, called the same way
    trivial = nacjax.jit(lambda x: x + 1.0)
    flat = np.concatenate(host)
    trivial(flat).block_until_ready()
    ts = []
    for _ in range(args.calls):
        t = time.perf_counter()
        trivial(flat).block_until_ready()
        ts.append(time.perf_counter() - t)
    floor_stats = percentiles(ts)

    # NumPy reference on the same numbers
    w = jax.tree_util.tree_map(np.asarray, params.regressor["weights"])
    stats = params.regressor["stats"]
    g = gains
    np_args = dict(
        stats_mean=np.asarray(stats.mean),
        stats_std=np.asarray(stats.std),
        lam=np.asarray(g.adaptive.lam),
        ks=np.asarray(g.adaptive.ks),
        k=np.asarray(g.adaptive.k),
        P=np.float32(g.adaptation.P),
        dt=np.float32(dt_ctrl),
        lo=np.asarray(lim.lower),
        hi=np.asarray(lim.upper),
        step=np.asarray(lim.max_step),
    )
    a0, last0 = np.asarray(params.a), np.asarray(state.last_command)
    cmd_np, _ = numpy_step(
        w, a_hat=a0, last=last0, q=q, qd=qd, qdes=qdes, qdes_d=qdes_d, qdes_dd=qdes_dd, **np_args
    )
    cmd_jax = np.asarray(
        compiled(params.regressor, state.a_hat, state.adapt_state, state.last_command, *dev)[0]
    )
    max_diff = float(np.abs(cmd_np - cmd_jax).max())
    rt_diff = float(np.abs(rt_first - cmd_jax).max())
    ts = []
    a_np = a0
    for _ in range(args.calls):
        t = time.perf_counter()
        cmd, a_np = numpy_step(
            w,
            a_hat=a_np,
            last=last0,
            q=q,
            qd=qd,
            qdes=qdes,
            qdes_d=qdes_d,
            qdes_dd=qdes_dd,
            **np_args,
        )
        ts.append(time.perf_counter() - t)
    np_stats = percentiles(ts)

    today = dt.date.today().isoformat()
    device = f"cpu-{os.cpu_count()}core"
    result = {
        "date": today,
        "device": device,
        "cpu": platform.processor() or platform.machine(),
        "jax": jax.__version__,
        "numpy_version": np.__version__,
        "python": platform.python_version(),
        "command": "python benchmarks/control_step.py " + " ".join(sys.argv[1:]),
        "network": "7 joints, widths 100/100, N = 200, tanh",
        "compile_s": compile_s,
        "nacjax_jit": jit_stats,
        "nacjax_jit_baked_weights": baked_stats,
        "nacjax_jit_baked_weights_numpy_inputs": baked_host_stats,
        "nacjax_realtime_step": rt_stats,
        "numpy": np_stats,
        "trivial_call_floor": floor_stats,
        "max_abs_command_difference": max_diff,
        "realtime_vs_jit_command_difference": rt_diff,
        "target_median_us": 25.0,
        "meets_target": rt_stats["median_us"] <= 25.0,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    stem = args.out / f"{today}-{device}-control_step"
    stem.with_suffix(".json").write_text(json.dumps(result, indent=1))
    md = (
        f"# Control step (7-DOF, N = 200) — {device} — {today}\n\nCommand: `{result['command']}`\n\n"
        "| implementation | median µs | p5 µs | p95 µs |\n|---|---|---|---|\n"
        f"| nacjax jitted step, weights as arguments | {jit_stats['median_us']:.1f} | {jit_stats['p5_us']:.1f} | {jit_stats['p95_us']:.1f} |\n"
        f"| nacjax jitted step, weights baked in | {baked_stats['median_us']:.1f} | {baked_stats['p5_us']:.1f} | {baked_stats['p95_us']:.1f} |\n"
        f"| nacjax jitted step, weights baked in, NumPy inputs | {baked_host_stats['median_us']:.1f} | {baked_host_stats['p5_us']:.1f} | {baked_host_stats['p95_us']:.1f} |\n"
        f"| nacjax `RealtimeStep` (weights compiled in, one state vector, NumPy in) | {rt_stats['median_us']:.1f} | {rt_stats['p5_us']:.1f} | {rt_stats['p95_us']:.1f} |\n"
        f"| a trivial jitted call (`x + 1` on one NumPy vector): the floor of any call | {floor_stats['median_us']:.1f} | {floor_stats['p5_us']:.1f} | {floor_stats['p95_us']:.1f} |\n"
        f"| NumPy, same arithmetic | {np_stats['median_us']:.1f} | {np_stats['p5_us']:.1f} | {np_stats['p95_us']:.1f} |\n\n"
        f"Commands agree to {max_diff:.2e} rad (NumPy against the jitted step); "
        f"`RealtimeStep` against the jitted step: {rt_diff:.2e} rad. Target: "
        f"`RealtimeStep`'s median <= 25 µs ({'met' if result['meets_target'] else 'missed'}).\n"
    )
    stem.with_suffix(".md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
