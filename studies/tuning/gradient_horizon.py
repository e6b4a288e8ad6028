"""Where does the closed loop's gradient grow? The forward-mode tangent of the tracking
error along one direction of the tuned fields, tick by tick, for a scenario and
ablations of it (each a set of ``--set`` overrides), in one process.

    python studies/tuning/gradient_horizon.py --scenario baxter-exp1 --params lam ks \\
        --set duration_s=5 --case paper= --case ideal-drive=plant.drive=ideal \\
        --out studies/tuning/records/DATE-DEVICE-gradient-horizon.json

A case may also set ``truncate_s`` and ``truncate_law_s`` (not config fields: the
truncated sensitivities of ``nacjax tune``), e.g. ``--case
law-2s=truncate_s=0.1;truncate_law_s=2``.

For each case: the largest |de/dz·v| over joints at each second and the time it first
exceeds 1e3 times its value at 0.5 s (``grows_at_s``), with the tracking error itself;
``v`` is one fixed random unit direction of ``z = log(values)``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax import _xla
from nacjax import experiments as ex
from nacjax.loops.fast import make_rollout
from nacjax.scenario.program import batch_inputs
from nacjax.storage import machine
from nacjax.tuning import differentiable, param_space, trajectories
from nacjax.tuning.loss import without_constraints
from nacjax.tuning.tune import resolve_params


def _sets(items):
    out = {}
    for s in items:
        if s:
            k, v = s.split("=", 1)
            out[k] = v
    return out


def measure(
    config,
    params,
    constraints: bool = True,
    truncate_s: float = 0.0,
    truncate_law_s: float | None = None,
) -> dict:
    paths_ = resolve_params(config, params)
    (one,) = trajectories(config, [1])
    inputs, sched = batch_inputs([one])
    single = jax.tree_util.tree_map(lambda x: x[0], (inputs, sched))
    space = param_space(paths_, *single)
    z0 = space.read(*single)
    plant = config.make_plant()
    if not constraints:
        plant = without_constraints(plant)
    loop = dataclasses.replace(
        config.loop(),
        truncate_ticks=round(truncate_s * config.run.control_hz),
        truncate_law_ticks=None
        if truncate_law_s is None
        else round(truncate_law_s * config.run.control_hz),
    )
    rollout = make_rollout(plant, config.make_controller(plant), loop, batched=True)

    def errors(z):
        i, _ = jax.vmap(lambda a, b: space.write(a, b, z))(inputs, sched)
        return rollout(i)[1].e[0]

    v = np.random.default_rng(0).standard_normal(z0.size).astype(np.float32)
    v /= np.linalg.norm(v)
    fn = _xla.jit(lambda z: jax.jvp(errors, (z,), (jnp.asarray(v),)))
    t0 = time.perf_counter()
    e, de = jax.block_until_ready(fn(z0))
    first = time.perf_counter() - t0
    e, de = np.asarray(e), np.asarray(de)
    hz = config.run.control_hz
    tan = np.max(np.abs(de), axis=1)
    err = np.max(np.abs(e), axis=1)
    marks = [x for x in (0.5, 1, 2, 3, 4, 5, 10, 15, 20, 25) if x * hz <= len(tan)]
    ref = tan[int(0.5 * hz) - 1]
    big = np.flatnonzero(~np.isfinite(tan) | (tan > 1e3 * max(ref, 1e-12)))
    worst = int(np.nanargmax(np.where(np.isfinite(tan), tan, np.inf)))
    return {
        "tangent_max_abs": {f"{x:g}s": float(tan[int(x * hz) - 1]) for x in marks},
        "error_max_abs_rad": {f"{x:g}s": float(err[int(x * hz) - 1]) for x in marks},
        "grows_at_s": None if big.size == 0 else float((big[0] + 1) / hz),
        "worst_tick": worst,
        "worst_joint": int(np.argmax(np.abs(de[worst])))
        if np.all(np.isfinite(de[worst]))
        else None,
        "first_call_s": first,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="baxter-exp1")
    ap.add_argument("--params", nargs="+", default=["lam", "ks"])
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument(
        "--case",
        action="append",
        default=[],
        metavar="NAME=F=V;F=V",
        help="an ablation: its name and its overrides (separated by ;); 'nocon' in the "
        "name turns MuJoCo's constraints off",
    )
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    base = _sets(args.set)
    cases = {}
    for c in args.case or ["paper="]:
        name, _, rest = c.partition("=")
        cases[name] = _sets(rest.split(";")) if rest else {}
    results = {}
    for name, over in cases.items():
        over = dict(over)
        cut = {"truncate_s": float(over.pop("truncate_s", 0.0))}
        law = over.pop("truncate_law_s", None)
        cut["truncate_law_s"] = None if law is None else float(law)
        config = differentiable(ex.get_config(args.scenario, {**base, **over}))
        params = args.params
        if config.controller.kind == "pd":
            params = ["k1", "k2"]
        r = measure(config, params, constraints="nocon" not in name, **cut)
        r["overrides"], r["params"], r["truncation"] = over, params, cut
        results[name] = r
        print(name, json.dumps(r), flush=True)
    record = {
        "command": "python studies/tuning/gradient_horizon.py " + " ".join(argv or sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(),
        "device": str(jax.devices()[0].device_kind),
        "jax": jax.__version__,
        "scenario": args.scenario,
        "set": base,
        "cases": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
