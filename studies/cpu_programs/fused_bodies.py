"""Baxter's MJX step with its static bodies fused (``plants.load_mjmodel``) against the
MJCF as written: trace, compile and run time of ``jit(vmap(10 × mjx.step))``.

Each case runs in a fresh process (the compilation cache off), the cases interleaved,
``--repeats`` times; medians are reported.

    python studies/cpu_programs/fused_bodies.py --out studies/cpu_programs/records/DATE-DEVICE-fused-bodies.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

CASE = r"""
import json, sys, time
import nacjax  # the XLA:CPU workaround before JAX starts
import jax, jax.numpy as jnp, mujoco, numpy as np
from nacjax import plants
from nacjax._mjx import mjx

path = str(plants.asset_path("baxter_left_arm.xml"))
m = plants.load_mjmodel(path) if {fused!r} else mujoco.MjModel.from_xml_path(path)
mx = mjx.put_model(m)

def roll(d, u):
    def body(d, _):
        return mjx.step(mx, d.replace(ctrl=u)), None
    return jax.lax.scan(body, d, None, length=10)[0].qpos

b = {batch}
d = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (b,) + x.shape), mjx.make_data(mx))
u = jnp.full((b, m.nu), 0.1)
f = nacjax.jit(jax.vmap(roll))
t = time.perf_counter(); lowered = f.lower(d, u); trace = time.perf_counter() - t
t = time.perf_counter(); c = lowered.compile(); comp = time.perf_counter() - t
q = np.asarray(c(d, u))
ts = []
for _ in range(20):
    t = time.perf_counter(); c(d, u).block_until_ready(); ts.append(time.perf_counter() - t)
print(json.dumps({{"nbody": int(m.nbody), "trace_s": trace, "compile_s": comp,
                  "run_ms": float(np.median(ts)) * 1e3, "qpos": q[0].tolist()}}))
"""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--batch", type=int, default=4)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    env = {**os.environ, "JAX_ENABLE_COMPILATION_CACHE": "false"}
    runs = {"as written": [], "fused": []}
    for _ in range(args.repeats):
        for name in runs:
            code = CASE.format(fused=name == "fused", batch=args.batch)
            out = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            )
            runs[name].append(json.loads(out.stdout.strip().splitlines()[-1]))
            print(name, {k: v for k, v in runs[name][-1].items() if k != "qpos"}, flush=True)

    import numpy as np

    def med(name, key):
        return float(np.median([r[key] for r in runs[name]]))

    keys = ("trace_s", "compile_s", "run_ms")
    summary = {n: {k: med(n, k) for k in keys} | {"nbody": runs[n][0]["nbody"]} for n in runs}
    ratio = {k: summary["fused"][k] / summary["as written"][k] for k in keys}
    q_diff = float(
        np.max(np.abs(np.subtract(runs["fused"][0]["qpos"], runs["as written"][0]["qpos"])))
    )
    import jax

    from nacjax.storage import machine

    result = {
        "command": "python studies/cpu_programs/fused_bodies.py " + " ".join(argv or sys.argv[1:]),
        "what": f"jit(vmap(10 x mjx.step)) of Baxter at batch {args.batch}, fresh processes",
        "median": summary,
        "fused_over_as_written": ratio,
        "qpos_max_abs_difference_after_10_steps": q_diff,
        "runs": {n: [{k: r[k] for k in keys} for r in rs] for n, rs in runs.items()},
        "device": str(jax.devices()[0].device_kind),
        "machine": machine(),
        "jax": jax.__version__,
        "date": time.strftime("%Y-%m-%d"),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps({k: result[k] for k in ("median", "fused_over_as_written")}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
