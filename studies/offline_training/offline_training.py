"""Offline training: time from scratch, and the trained network as pure feedforward.

For each shipped network, reads the training report written by ``nacjax train``
(collection and training seconds, test error). Then, on an unseen multi-joint
sinusoid (seed 123, not one of the 30 training trajectories), compares on Baxter:

* PD baseline ``θ_m = θ_d − K₁e − K₂ė`` with K₁ = 0.2, K₂ = 0 (K₂ > 0.01 is
  unstable in this simulation, see docs/traps.md);
* the shipped network as pure feedforward: ``θ_m = Y(θ̇_d, θ_d, θ̇_d, θ̈_d) a``,
  i.e. the learned inverse dynamics evaluated on the reference (no feedback,
  ``â`` fixed).

    python studies/offline_training/offline_training.py
    python studies/offline_training/offline_training.py --network results/train-baxter-5ep/network --tag 5ep

Writes ``studies/offline_training/records/<date>-<device>-offline_training.json`` and ``.md``.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import nacjax
from nacjax import checkpoint, controllers, loops, plants, references
from nacjax.metrics import per_joint_norms


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--network", help="a Baxter checkpoint (default: the shipped network)")
    ap.add_argument("--tag", default="", help="suffix for the result file names")
    args = ap.parse_args(argv)
    plant = plants.baxter()
    if args.network:
        net, params, net_cfg = checkpoint.restore(args.network)
    else:
        net, params, net_cfg = checkpoint.shipped("baxter")
    ref = references.random_sinusoids(123, plant.joint_range, freq_range=(0.05, 0.3), fill=0.4)
    n_ticks = 2000
    t = jnp.arange(n_ticks) * plant.control_dt
    R = jax.vmap(ref)(t)
    ff = jax.vmap(lambda q, qd, qdd: net.apply(params, qd, q, qd, qdd))(R.q, R.qd, R.qdd)

    def open_loop(cmd):
        _, m = plants.rollout(plant, plants.nominal(plant), plants.reset(plant, R.q[0]), cmd)
        return m.q

    # the state after tick k is the state at the start of tick k + 1
    q_ff = np.asarray(nacjax.jit(open_loop)(ff))
    e_ff = np.concatenate([np.zeros((1, 7)), q_ff[:-1] - np.asarray(R.q[1:])])

    ctrl = controllers.make_controller(
        None, kind="pd", limits=controllers.limits_from_plant(plant), dt=plant.control_dt
    )
    pd = controllers.default_gains(7).replace(pd=controllers.pd_gains(7, 0.2, 0.0))
    inputs = loops.make_inputs(plant, ref, pd)
    _, log = nacjax.jit(loops.make_rollout(plant, ctrl, loops.LoopConfig(n_ticks=n_ticks)))(inputs)
    e_pd = np.asarray(log.e)

    pd, nn = per_joint_norms(e_pd), per_joint_norms(e_ff)
    fro = {"pd": float(np.linalg.norm(e_pd)), "feedforward": float(np.linalg.norm(e_ff))}
    reports = {}
    for name in ("baxter", "pendulum"):
        rep = json.loads(plants.asset_path(f"networks/{name}/report.json").read_text())
        reports[name] = {
            k: rep[k] for k in ("collect_seconds", "train_seconds", "epochs", "steps", "device")
        }
        reports[name]["test_normalised_error_per_joint"] = rep["test"]["normalised_error_per_joint"]
    today = dt.date.today().isoformat()
    device = (
        f"cpu-{os.cpu_count()}core"
        if jax.default_backend() == "cpu"
        else jax.devices()[0].device_kind
    )
    result = {
        "date": today,
        "device": device,
        "command": " ".join(
            [
                "python studies/offline_training/offline_training.py",
                *(sys.argv[1:] if argv is None else argv),
            ]
        ),
        "network": args.network or "assets/networks/baxter (shipped)",
        "network_epochs": net_cfg.get("train", {}).get("epochs"),
        "training": reports,
        "reference": "random_sinusoids(seed=123, freq 0.05-0.3 Hz, fill 0.4), 20 s",
        "joints": list(plant.joint_names),
        "pd_k1_0.2_k2_0": pd,
        "network_feedforward": nn,
        "frobenius": fro,
    }
    out = Path(__file__).resolve().parent / "records"
    out.mkdir(parents=True, exist_ok=True)
    stem = out / f"{today}-{device}-offline_training{'-' + args.tag if args.tag else ''}"
    stem.with_suffix(".json").write_text(json.dumps(result, indent=1))
    lines = [
        f"# Offline training and feedforward tracking — {device} — {today}",
        "",
        f"Command: `{result['command']}` (training times from `assets/networks/*/report.json`, "
        "written by `python scripts/train_shipped_networks.py`)",
        "",
        "| plant | epochs | collection s | training s | test normalised error per joint |",
        "|---|---|---|---|---|",
    ]
    for name, r in reports.items():
        errs = ", ".join(f"{x:.3f}" for x in r["test_normalised_error_per_joint"])
        lines.append(
            f"| {name} | {r['epochs']} | {r['collect_seconds']:.1f} | {r['train_seconds']:.1f} | {errs} |"
        )
    lines += [
        "",
        "Baxter, unseen sinusoid, 20 s: ℓ₂ (ℓ∞) of the tracking error per joint, rad",
        "",
        f"Network: {result['network']}, {result['network_epochs']} epochs.",
        "",
        "| joint | PD (K₁ = 0.2, K₂ = 0) | network feedforward |",
        "|---|---|---|",
    ]
    for j, name in enumerate(plant.joint_names):
        lines.append(
            f"| {name} | {pd['l2'][j]:.3f} ({pd['linf'][j]:.4f}) | {nn['l2'][j]:.3f} ({nn['linf'][j]:.4f}) |"
        )
    lines.append(f"| all (Frobenius) | {fro['pd']:.3f} | {fro['feedforward']:.3f} |")
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
