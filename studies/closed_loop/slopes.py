"""The networks' slopes in the measured states, which act as feedback gains in the
paper's form: along baxter-exp1's references, ``∂θ_m/∂θ̇`` through the network's
measured-velocity slot (``θ_m = Y(θ̇_r, θ, θ̇, θ̈_r) a``, the output layer as shipped)
and ``∂θ_m/∂θ``, per joint (the diagonal), for two networks side by side, beside the
controller's own velocity gain ``K_s`` on ``s``.

The command's total velocity gain on joint ``i`` is ``J_ii − K_s,i`` (through ``s =
ė + Λe``): below zero it damps. A network whose ``J_ii`` grows toward ``K_s,i`` takes
that damping away; regression never sees ``J`` alone (its samples have ``θ̇_r = θ̇``).

    python studies/closed_loop/slopes.py --networks baxter-rethink baxter-rethink-closed-loop \\
        --out studies/closed_loop/records/DATE-DEVICE/slopes.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from nacjax.experiments import get_config, with_overrides
from nacjax.references import at_times
from nacjax.scenario.common import load_network


def slopes(network: str, seeds, stride: int = 10) -> dict:
    net, params = load_network(network)
    base = get_config("baxter-exp1")
    plant = base.make_plant()
    out = {"velocity": [], "position": []}
    for s in seeds:
        cfg = with_overrides(base, {"reference.seed": int(s)})
        t = np.arange(0.0, cfg.run.duration_s, stride / cfg.run.control_hz)
        ref = at_times(cfg.make_reference(plant), t)

        def command(q, qd, qd_r, qdd_r):
            return net.regressor(params.regressor, qd_r, q, qd, qdd_r) @ params.a

        jv = jax.vmap(jax.jacfwd(command, argnums=1))(ref.q, ref.qd, ref.qd, ref.qdd)
        jq = jax.vmap(jax.jacfwd(command, argnums=0))(ref.q, ref.qd, ref.qd, ref.qdd)
        out["velocity"].append(np.asarray(jnp.diagonal(jv, axis1=1, axis2=2)).mean(0))
        out["position"].append(np.asarray(jnp.diagonal(jq, axis1=1, axis2=2)).mean(0))
    return {k: np.mean(v, axis=0).tolist() for k, v in out.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--networks", nargs="+", required=True)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    base = get_config("baxter-exp1")
    seeds = [base.reference.seed, *base.reference.more_seeds]
    rows = {n: slopes(n, seeds) for n in args.networks}
    ks = list(base.controller.ks)
    from nacjax.runs import provenance

    record = {
        **provenance(),
        "command": " ".join(sys.argv),
        "seeds": seeds,
        "joints": list(base.make_plant().joint_names),
        "ks": ks,
        "networks": rows,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=1))
    joints = record["joints"]
    print("mean over the references of the diagonal of dθ_m/dθ̇ (network's slot):")
    print("| | " + " | ".join(joints) + " |")
    print("|---|" + "---|" * len(joints))
    print("| K_s | " + " | ".join(f"{x:.3f}" for x in ks) + " |")
    for n, r in rows.items():
        print(f"| {n} | " + " | ".join(f"{x:.3f}" for x in r["velocity"]) + " |")
    print("\nmean diagonal of dθ_m/dθ:")
    for n, r in rows.items():
        print(f"| {n} | " + " | ".join(f"{x:.3f}" for x in r["position"]) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
