"""How well could the adaptive controller do on ``baxter-exp1`` with a perfect model?

The paper's controller is ``θ_m = Y(θ̇_r, θ, θ̇, θ̈_r) â − K_s s − k sgn(s)``; the
network ``Y â`` stands for the inverse of the series-elastic plant. Here the
network is replaced by the exact rigid-body inverse of the simulated arm: one
column ``Y = θ + K⁻¹ τ(θ, θ̇, θ̈_r)`` (``τ`` from ``mjx.inverse``: inertia,
Coriolis, gravity and joint damping at the measured state and the reference
acceleration; ``K`` the springs), with ``â = 1`` (adapting, law and gains as in
the experiment). Whatever gap remains to PD is the controller structure and
gains on this plant, not the network.

Runs ``baxter-exp1`` (or ``--scenario baxter-exp1-ideal`` / ``baxter-exp1-tuned``):
the PD baseline, the scenario's network at each adaptation gain of ``--P`` (one
batch) and this oracle, and writes ``--out`` (``metrics.json``, ``table.md``).

    python studies/exact_model_bound/oracle_exp1.py [--scenario S] [--set FIELD=VALUE ...] [--P 1e-5 1e-3]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np

from nacjax._mjx import mjx
from nacjax.experiments import BaxterExp1, get_config, with_overrides
from nacjax.metrics import per_joint_norms
from nacjax.networks import NetworkParams
from nacjax.plants.friction import friction_torque
from nacjax.scenario.program import run_configs
from nacjax.storage import write_text_atomic

ROOT = Path(__file__).resolve().parents[2]


class InverseModelRegressor:
    """``Y = [θ + K⁻¹ (τ(θ, θ̇₂, θ̈) + τ_drive(θ̇₂) − g b(θ, θ̇₂))]``, one column (``N = 1``).

    ``τ`` from ``mjx.inverse`` (inertia, Coriolis, gravity, the MJCF's joint damping);
    on a plant with a drive (``nacjax.plants.drive``), ``τ_drive`` its joint losses and
    ``g b`` the bias-force feedforward the drive adds by itself (gravity compensation).
    The servo's lag is not inverted (that would need θ⃛): the oracle is exact on the
    ideal plant, exact up to the servo lag on a drive.
    """

    def __init__(self, plant):
        self.model = plant.model
        self.stiffness = jnp.asarray(plant.stiffness, jnp.float32)
        self.drive = plant.drive
        self.n_features = 1

    def regressor(self, regressor_params, qd1, q, qd2, qdd):
        del regressor_params, qd1
        d = mjx.make_data(self.model).replace(qpos=q, qvel=qd2, qacc=qdd)
        tau = mjx.inverse(self.model, d).qfrc_inverse
        if self.drive is not None:  # the ideal plant (eq. 1) has none
            tau = tau - friction_torque(self.drive.losses, qd2)
            bias = mjx.forward(self.model, d).qfrc_bias
            tau = tau - self.drive.gravity_ff * bias
        return (q + tau / self.stiffness)[:, None]

    def apply(self, params, qd1, q, qd2, qdd):
        return self.regressor(params.regressor, qd1, q, qd2, qdd) @ params.a


@dataclasses.dataclass(frozen=True)
class OracleExp1(BaxterExp1):
    name: ClassVar[str] = "baxter-exp1-oracle"

    def network_and_params(self):
        if self.controller.kind != "adaptive":
            return None, None
        net = InverseModelRegressor(self.make_plant())
        return net, NetworkParams(regressor={}, a=jnp.ones((1,), jnp.float32))


def _l2(cfg, logs, i):
    _, es = cfg.samples(np.asarray(logs.t[i]), np.asarray(logs.e[i]))
    return np.asarray(per_joint_norms(es)["l2"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--scenario",
        default="baxter-exp1",
        help="baxter-exp1 (calibrated drive), baxter-exp1-ideal or baxter-exp1-tuned",
    )
    ap.add_argument("--set", action="append", default=[], metavar="FIELD=VALUE")
    ap.add_argument(
        "--P", type=float, nargs="+", help="adaptation gains for the network (one batch)"
    )
    ap.add_argument("--out", type=Path, help="default results/SCENARIO-oracle")
    args = ap.parse_args(argv)
    args.out = args.out or ROOT / "results" / f"{args.scenario}-oracle"
    overrides = dict(kv.split("=", 1) for kv in args.set)
    base = get_config(args.scenario, overrides)
    pd_cfg = with_overrides(base, {"controller.kind": "pd"})
    _, _, logs, _ = run_configs([pd_cfg])
    rows = {"pd": _l2(pd_cfg, logs, 0)}
    gains = args.P or [base.law.P]
    net_cfgs = [with_overrides(base, {"law.P": float(p)}) for p in gains]
    _, _, logs, _ = run_configs(net_cfgs)
    for i, p in enumerate(gains):
        rows[f"network P={p:g}"] = _l2(net_cfgs[i], logs, i)
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    oracle = OracleExp1(**fields)
    _, _, logs, _ = run_configs([oracle])
    rows[f"oracle P={base.law.P:g}"] = _l2(oracle, logs, 0)
    pd = rows["pd"]
    imp = {k: 100 * (1 - v / pd) for k, v in rows.items() if k != "pd"}
    names = list(base.make_plant().joint_names)
    cmd = " ".join(sys.argv[1:] if argv is None else argv)
    cols = list(imp)
    lines = [
        f"# {args.scenario}: PD, the network ({base.controller.network}) and the exact inverse model",
        "",
        f"Command: `python studies/exact_model_bound/oracle_exp1.py {cmd}` (jax {jax.__version__}, "
        f"{jax.devices()[0].platform}). ℓ2 of the tracking error per joint (rad, "
        f"{base.run.metric_hz:g} Hz samples) and the improvement over PD in percent.",
        "",
        "| joint | PD ℓ2 | " + " | ".join(f"{c} ℓ2 | %" for c in cols) + " |",
        "|---|---|" + "---|---|" * len(cols),
    ]
    for j, nm in enumerate(names):
        cells = " | ".join(f"{rows[c][j]:.4f} | {imp[c][j]:.1f}" for c in cols)
        lines.append(f"| {nm} | {pd[j]:.4f} | {cells} |")
    lines.append("| mean | | " + " | ".join(f"| {np.mean(imp[c]):.1f}" for c in cols) + " |")
    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(
        args.out / "metrics.json",
        json.dumps(
            {
                "scenario": args.scenario,
                "overrides": overrides,
                "command": f"python studies/exact_model_bound/oracle_exp1.py {cmd}",
                "joints": names,
                "l2": {k: v.tolist() for k, v in rows.items()},
                "improvement_percent_l2": {k: v.tolist() for k, v in imp.items()},
            },
            indent=1,
        ),
    )
    write_text_atomic(args.out / "table.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
