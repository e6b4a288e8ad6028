"""What the dominant part of a control step — the regressor ``Y`` and ``θ_m = Y â`` with
the normalised law's ``â`` update — costs as NumPy on the host, against the same
computation as one jitted JAX call, for a shipped network: the measurement behind the
choice of a dispatch-free control step (docs/realtime.md).

    python benchmarks/numpy_regressor.py --network servo-arm --out benchmarks/results

The NumPy forward is checked against ``RegressorNetwork.regressor`` first (the same
numbers to float32 rounding); both are then timed over ``--calls`` calls (median, p99).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def numpy_regressor(net, regressor_params):
    """``(qd1, q, qd2, qdd) -> Y``: the MIMO network's forward in NumPy (float32)."""
    w = {
        k: {n: np.asarray(v, np.float32) for n, v in d.items()}
        for k, d in regressor_params["weights"].items()
    }
    mean = np.asarray(regressor_params["stats"].mean, np.float32)
    std = np.asarray(regressor_params["stats"].std, np.float32)
    position = net.config.position_feature

    def one(x):  # x: (4, n) normalised
        qd1, q, qd2, qdd = x
        h = np.tanh(np.concatenate([q, qd2]) @ w["fc1"]["kernel"] + w["fc1"]["bias"])
        h = np.tanh(h @ w["fc2"]["kernel"] + w["fc2"]["bias"])
        h = h @ w["fc3"]["kernel"] + w["fc3"]["bias"]
        ch = np.stack([h, qd1, qdd], axis=-1)
        ch = np.tanh(ch @ w["conv1"]["kernel"] + w["conv1"]["bias"])
        return np.tanh(ch @ w["conv2"]["kernel"] + w["conv2"]["bias"])

    def regressor(qd1, q, qd2, qdd):
        a = (np.stack([qd1, q, qd2, qdd]) - mean) / std
        b = (np.stack([qd2, q, qd1, qdd]) - mean) / std
        y = 0.5 * (one(a) + one(b))
        return np.concatenate([q[:, None], y], axis=1) if position else y

    return regressor


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--network", default="servo-arm")
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results"))
    args = ap.parse_args(argv)
    import jax
    import jax.numpy as jnp

    import nacjax
    from nacjax import checkpoint
    from nacjax.bench.timing import result_header, write_result

    net, params, _ = checkpoint.shipped(args.network)
    n = net.config.n_joints
    rng = np.random.default_rng(0)
    x = [rng.normal(0, 0.5, n).astype(np.float32) for _ in range(4)]
    s = rng.normal(0, 0.01, n).astype(np.float32)
    a = np.asarray(params.a, np.float32)
    P, gamma, dt = 0.05, 1.0, 0.01
    ours = numpy_regressor(net, params.regressor)

    def numpy_step(a, s, *x):
        Y = ours(*x)
        theta = Y @ a
        a = a - dt * P * (Y.T @ s) / (1.0 + gamma * np.sum(Y * Y))
        return theta, a

    @nacjax.jit
    def jax_step(a, s, *x):
        Y = net.regressor(params.regressor, *x)
        return Y @ a, a - dt * P * (Y.T @ s) / (1.0 + gamma * jnp.sum(Y * Y))

    want = np.asarray(net.regressor(params.regressor, *map(jnp.asarray, x)))
    np.testing.assert_allclose(ours(*x), want, atol=2e-5)
    result = {**result_header("benchmarks/numpy_regressor.py", argv), "network": args.network}
    result["cases"] = {}
    for name, fn in (
        ("NumPy", lambda: numpy_step(a, s, *x)),
        ("JAX, one jitted call", lambda: jax.block_until_ready(jax_step(a, s, *x))),
    ):
        for _ in range(50):
            fn()
        times = []
        for _ in range(args.calls):
            t = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t)
        us = 1e6 * np.asarray(times)
        result["cases"][name] = {
            "median_us": float(np.median(us)),
            "p99_us": float(np.percentile(us, 99)),
        }
        print(name, result["cases"][name], flush=True)
    md = [
        f"# The regressor and the law's update, NumPy against JAX, {result['device']}, {result['date']}",
        "",
        f"`{result['command']}` (network {args.network}, back to back)",
        "",
        "| path | median µs | p99 µs |",
        "|---|---|---|",
    ]
    md += [
        f"| {k} | {c['median_us']:.0f} | {c['p99_us']:.0f} |" for k, c in result["cases"].items()
    ]
    write_result(args.out, f"numpy_regressor-{args.network}", result, "\n".join(md) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
