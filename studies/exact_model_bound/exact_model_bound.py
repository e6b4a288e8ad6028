"""How much better than PD can the paper's controller be on the calibrated Baxter, with
the exact model in place of the network? MuJoCo C + NumPy, a loop of its own: only the
MJCF, the drive files and the reference recipe are nacjax's.

The drive of ``nacjax.plants.drive`` is written out again here, stage by stage (latency,
gravity feedforward, first-order servo, damping across the spring, joint friction), so
that this loop is a reference for nacjax's rather than a copy of it; its PD rows are
compared with nacjax's own PD (``nacjax experiment baxter-exp1``) in the README.

Controllers, at 100 Hz, the paper's K₁ = 0.2, K₂ = 0.1, Λ and K_s:

- ``pd``: ``θ_m = θ_d − K₁ e − K₂ ė``;
- ``paper``: eq. 6 with ``Y â`` replaced by the exact command at ``(θ̇_r, θ, θ̇, θ̈_r)``,
  ``θ + K⁻¹(M θ̈_r + C(θ, θ̇_r) θ̇_r + G + D θ̇_r) − g b(θ, θ̇)/K + (τ + L) θ̇_r``
  (``D`` the MJCF's and the drive's viscous friction, ``b`` the drive's bias
  feedforward, ``τ`` the servo's time constant and ``L`` the latency: the servo lead),
  minus ``K_s s``;
- ``desired``: the same exact command evaluated along the reference
  ``(θ̇_d, θ_d, θ̇_d, θ̈_d)`` (Sadegh & Horowitz's desired compensation), minus ``K_s s``.

    python studies/exact_model_bound/exact_model_bound.py --out studies/exact_model_bound/records/DATE-DEVICE
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from nacjax import plants, references

LAMBDA = np.array([3.0, 6.0, 3.0, 20.0, 10.0, 10.0, 10.0])
KS = np.array([0.1, 0.01, 0.01, 0.1, 0.01, 0.01, 0.01])
K1, K2 = 0.2, 0.1
HZ = 100.0
NAMES = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")


def drive_spec(name: str) -> dict:
    spec = json.loads(plants.asset_path(plants.BAXTER_DRIVES[name]).read_text())["drive"]
    return {k: np.asarray(v, float) if k != "rate_limit" else v for k, v in spec.items()}


def rollout(name: str, mode: str, seed: int, duration: float = 25.0) -> np.ndarray:
    """The error ``θ − θ_d`` at each tick, ``(ticks, 7)``."""
    drv = drive_spec(name)
    m = mujoco.MjModel.from_xml_path(str(plants.asset_path("baxter_left_arm.xml")))
    d, dinv, dbias = mujoco.MjData(m), mujoco.MjData(m), mujoco.MjData(m)
    K = m.actuator_gainprm[:7, 0].copy()
    vlim = m.numeric_data[m.numeric_adr[0] : m.numeric_adr[0] + 7].copy()
    jr = m.jnt_range[:7].copy()
    ref = references.random_sinusoids(seed, jr, freq_range=(0.1, 0.25), fill=0.4)
    amp, freq, ph, off = (
        np.asarray(x, float) for x in (ref.amplitude, ref.frequency, ref.phase, ref.offset)
    )
    w = 2 * np.pi * freq

    def at(t):
        arg = w * t + ph
        return (
            off + (amp * np.sin(arg)).sum(1),
            (amp * w * np.cos(arg)).sum(1),
            -(amp * w * w * np.sin(arg)).sum(1),
        )

    dt = m.opt.timestep
    sub = round(1.0 / HZ / dt)
    tau, c = drv["servo_tau"], drv["spring_damping"]
    visc, coul = (
        drv["viscous"] * np.ones(7),
        drv["coulomb"] * np.ones(7) if "coulomb" in drv else np.zeros(7),
    )
    g, lat = float(drv["gravity_ff"]), int(drv["latency_steps"])
    lead = tau + lat * dt

    def bias(q, v):
        dbias.qpos[:7], dbias.qvel[:7] = q, v
        mujoco.mj_forward(m, dbias)
        return dbias.qfrc_bias[:7].copy()

    def exact(q, v_meas, v_c, a):
        dinv.qpos[:7], dinv.qvel[:7], dinv.qacc[:7] = q, v_c, a
        mujoco.mj_inverse(m, dinv)
        torque = dinv.qfrc_inverse[:7] + visc * v_c
        return q + (torque - g * bias(q, v_meas)) / K + lead * v_c

    q0 = at(0.0)[0]
    d.qpos[:7] = q0
    mujoco.mj_forward(m, d)
    motor, last, prev = q0.copy(), q0.copy(), q0.copy()
    n = round(duration * HZ)
    err = np.zeros((n, 7))
    for k in range(n):
        qd_, vd, ad = at(k / HZ)
        q, v = d.qpos[:7].copy(), d.qvel[:7].copy()
        e, ed = q - qd_, v - vd
        err[k] = e
        s = ed + LAMBDA * e
        if mode == "pd":
            cmd = qd_ - K1 * e - K2 * ed
        elif mode == "paper":
            cmd = exact(q, v, vd - LAMBDA * e, ad - LAMBDA * ed) - KS * s
        else:  # desired compensation
            cmd = exact(qd_, vd, vd, ad) - KS * s
        step = vlim / HZ  # nacjax's command saturation: joint range and velocity limit
        cmd = np.clip(cmd, np.maximum(jr[:, 0], last - step), np.minimum(jr[:, 1], last + step))
        last = cmd
        for j in range(sub):
            u = prev if j < lat else cmd
            target = u + g * bias(d.qpos[:7], d.qvel[:7]) / K
            new = target + np.exp(-dt / tau) * (motor - target)
            mdot = (new - motor) / dt
            motor = new
            d.ctrl[:7] = motor
            vel = d.qvel[:7]
            d.qfrc_applied[:7] = c * (mdot - vel) - visc * vel - coul * np.tanh(vel / 0.05)
            mujoco.mj_step(m, d)
        prev = cmd
        if not np.all(np.isfinite(d.qpos)):
            err[k:] = np.nan
            break
    return err


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drives", nargs="+", default=list(plants.BAXTER_DRIVES))
    ap.add_argument("--seeds", nargs="+", type=int, default=[101, 102, 103, 104, 105, 106])
    ap.add_argument("--modes", nargs="+", default=["pd", "paper", "desired"])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    l2 = {}
    for drive in args.drives:
        for mode in args.modes:
            rows = []
            for seed in args.seeds:
                e = rollout(drive, mode, seed)
                rows.append(np.sqrt((e**2).sum(0)).tolist())
            l2[f"{drive}/{mode}"] = rows
            print(
                f"{drive} {mode}: l2 (seed {args.seeds[0]}) "
                + " ".join(f"{x:.2f}" for x in rows[0]),
                flush=True,
            )
    result = {
        "date": datetime.date.today().isoformat(),
        "machine": platform.processor() or platform.machine(),
        "command": "python studies/exact_model_bound/exact_model_bound.py "
        + " ".join(argv or sys.argv[1:]),
        "seeds": args.seeds,
        "joints": list(NAMES),
        "l2": l2,
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    md = [
        f"# Exact model against PD on the calibrated Baxter ({result['date']})",
        "",
        f"`{result['command']}`, {result['wall_s']} s. ℓ₂ improvement over PD, %:"
        f" seed {args.seeds[0]}, and the median (min…max) over seeds {args.seeds[1:]}.",
        "",
        "| drive | form | " + " | ".join(NAMES) + " | mean |",
        "|---|---|" + "---|" * 8,
    ]
    for drive in args.drives:
        pd = np.array(l2[f"{drive}/pd"])
        for mode in args.modes:
            if mode == "pd":
                continue
            imp = 100 * (1 - np.array(l2[f"{drive}/{mode}"]) / pd)
            imp = np.concatenate([imp, imp.mean(1, keepdims=True)], 1)
            first = " | ".join(f"{x:.0f}" for x in imp[0])
            md.append(f"| {drive} | {mode}, seed {args.seeds[0]} | {first} |")
            if len(args.seeds) > 1:
                rest = imp[1:]
                cells = " | ".join(
                    f"{np.median(rest[:, j]):.0f} ({rest[:, j].min():.0f}…{rest[:, j].max():.0f})"
                    for j in range(8)
                )
                md.append(f"| {drive} | {mode}, other seeds | {cells} |")
        md.append(
            f"| {drive} | PD ℓ₂, seed {args.seeds[0]} | "
            + " | ".join(f"{x:.2f}" for x in pd[0])
            + " | |"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "exact_model_bound.json").write_text(json.dumps(result, indent=1))
    (args.out / "README.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main(sys.argv[1:])
