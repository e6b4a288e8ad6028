"""Diagnostic: which loops are stable through the zero-order hold, at 100 Hz and 500 Hz.

In the outer-loop model the motor position follows the command at once, so any
velocity feedback in the command acts on the light elbow and wrist links through
the hold. This runs, on Baxter and an unseen 10 s sinusoid, the PD baseline with
the paper's gains (0.2, 0.1) and the adaptive controller with the shipped network
and adaptation off (paper Λ, K_s = paper or 0, k = 0), at two control rates, and
reports each joint's RMS error (rad) and the share of ticks where the command
saturated. It also reports the shipped network's sensitivities ∂θ_m/∂θ̇₁,
∂θ_m/∂θ̇₂ and ∂θ_m/∂θ̈ at one point of the reference, to set beside the true
``M_ii / k_p`` of the acceleration path.

    python studies/law_rate/sampled_stability.py
"""

from __future__ import annotations

import datetime as dt
import json
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

import nacjax
from nacjax import checkpoint, controllers, loops, plants, references

LAM = [3, 6, 3, 20, 10, 10, 10]
KS = [0.1, 0.01, 0.01, 0.1, 0.01, 0.01, 0.01]


def main() -> int:
    net, params, _ = checkpoint.shipped("baxter")
    ref = references.random_sinusoids(
        123, plants.baxter().joint_range, freq_range=(0.05, 0.3), fill=0.4
    )
    rows = []
    for control_dt in (0.01, 0.002):
        plant = plants.baxter(control_dt=control_dt)
        base = controllers.default_gains(7, lam=LAM, ks=KS, k=0.0)
        cases = {
            "PD (0.2, 0.1)": ("pd", base.replace(pd=controllers.pd_gains(7, 0.2, 0.1))),
            "PD (0.2, 0)": ("pd", base.replace(pd=controllers.pd_gains(7, 0.2, 0.0))),
            "network, adaptation off, paper Ks": ("adaptive", base),
            "network, adaptation off, Ks = 0": (
                "adaptive",
                base.replace(adaptive=controllers.adaptive_gains(7, lam=LAM, ks=0.0, k=0.0)),
            ),
        }
        for name, (kind, gains) in cases.items():
            ctrl = controllers.make_controller(
                net if kind == "adaptive" else None, kind=kind, plant=plant, switching="saturation"
            )
            inputs = loops.make_inputs(plant, ref, gains, net=params, adapt_on_time=1e9)
            run = nacjax.jit(
                loops.make_rollout(plant, ctrl, loops.LoopConfig(n_ticks=round(10 / control_dt)))
            )
            _, log = run(inputs)
            e = np.asarray(log.e, dtype=np.float64)
            rows.append(
                {
                    "rate_hz": round(1 / control_dt),
                    "case": name,
                    "rms_error": np.sqrt(np.mean(e**2, axis=0)).tolist(),
                    "saturated_share": float(np.asarray(log.saturated).mean()),
                }
            )
            print(
                rows[-1]["rate_hz"],
                name,
                np.round(rows[-1]["rms_error"], 4),
                rows[-1]["saturated_share"],
                flush=True,
            )
    r = ref(1.0)
    jac = {
        "d_theta_m/d_qd1": jax.jacfwd(lambda v: net.apply(params, v, r.q, r.qd, r.qdd))(r.qd),
        "d_theta_m/d_qd2": jax.jacfwd(lambda v: net.apply(params, r.qd, r.q, v, r.qdd))(r.qd),
        "d_theta_m/d_qdd": jax.jacfwd(lambda v: net.apply(params, r.qd, r.q, r.qd, v))(r.qdd),
    }
    m = mujoco.MjModel.from_xml_path(plants.baxter().path)
    d = mujoco.MjData(m)
    d.qpos[:] = np.asarray(r.q)
    mujoco.mj_forward(m, d)
    full = np.zeros((7, 7))
    mujoco.mj_fullM(m, d, full)
    sens = {k: np.diag(np.asarray(v)).tolist() for k, v in jac.items()}
    sens["true M_ii/k_p"] = (np.diag(full) / m.actuator_gainprm[:, 0]).tolist()
    # The pendulum network, at rest at q = 0.2: in training θ̇₁ ≡ θ̇₂, so only the sum of
    # the two sensitivities is determined by the data; in the controller θ̇₁ = θ̇_r ≠ θ̇.
    pnet, pparams, _ = checkpoint.shipped("pendulum")
    one = jnp.ones(1)
    pend = {
        name: float(
            jax.grad(
                lambda v, i=i: pnet.apply(
                    pparams,
                    *[v * one if j == i else x * one for j, x in enumerate((0.1, 0.2, 0.1, 0.0))],
                )[0]
            )((0.1, 0.2, 0.1, 0.0)[i])
        )
        for i, name in enumerate(
            ("d_theta_m/d_qd1", "d_theta_m/d_q", "d_theta_m/d_qd2", "d_theta_m/d_qdd")
        )
    }
    pend["true: d/d_q = 1 + m g l_c cos(q) / k_p"] = 1 + 9.81 * 0.25 * float(np.cos(0.2)) / 50
    pend["true: d/d_qdd = I / k_p"] = (0.5**2 / 12 + 0.25**2) / 50
    sens_pendulum = pend
    today = dt.date.today().isoformat()
    device = f"cpu-{os.cpu_count()}core"
    result = {
        "date": today,
        "device": device,
        "command": "python studies/law_rate/sampled_stability.py",
        "rows": rows,
        "network_sensitivity_diagonal": sens,
    }
    out = Path(__file__).resolve().parent / "records"
    stem = out / f"{today}-{device}-sampled_stability"
    stem.with_suffix(".json").write_text(json.dumps(result, indent=1))
    lines = [
        f"# Stability through the zero-order hold — {device} — {today}",
        "",
        f"Command: `{result['command']}`",
        "",
        "| rate | case | RMS error per joint (rad) | saturated ticks |",
        "|---|---|---|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['rate_hz']} Hz | {row['case']} | "
            + " ".join(f"{x:.3f}" for x in row["rms_error"])
            + f" | {100 * row['saturated_share']:.1f} % |"
        )
    lines += [
        "",
        "Shipped network, diagonal sensitivities at t = 1 s of the reference:",
        "",
        "| quantity | " + " | ".join(plants.baxter().joint_names) + " |",
        "|---" * 8 + "|",
    ]
    for k, v in sens.items():
        lines.append(f"| {k} | " + " | ".join(f"{x:.2e}" for x in v) + " |")
    lines += [
        "",
        "Shipped pendulum network at q = 0.2, θ̇₁ = θ̇₂ = 0.1 (the two velocity slots carry the same",
        "signal in training):",
        "",
    ]
    lines += [f"- {k}: {v:.4g}" for k, v in sens_pendulum.items()]
    stem.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
