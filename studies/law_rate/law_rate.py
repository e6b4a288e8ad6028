"""Which adaptation rates can one Euler step per 100 Hz tick carry on the calibrated Baxter?

The linearised sampled loop of :mod:`nacjax.adaptation.sampled` per joint (link
inertia ``M_ii`` at the reference's poses, spring ``K``, the drive's servo ``τ`` and
damping across the spring, the scenario's ``Λ``, ``K_s``, ``Δt``), coupled through the
law's ``G = P Y Yᵀ`` (or normalised) of the ``baxter-rethink`` network along
baxter-exp1's reference: the spectral radius of the loop's one-tick map every 0.1 s, for
the paper's law at P = 0.05 and 1e-4 and the normalised law at P = 0.05, beside what
baxter-exp1 measured with each. Also each joint's own bound on ``P ‖Y_i‖²`` and the rate
it gets.

    python studies/law_rate/law_rate.py --out studies/law_rate/records/DATE-DEVICE
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from nacjax import checkpoint, plants
from nacjax import experiments as ex
from nacjax.adaptation.sampled import JointLoop, largest_rate, loop_radius

ZETAS = (0.0, 0.05, 0.2, 0.5, 1.0)
LAWS = {  # name: (P, normalised)
    "paper P=0.05": (0.05, False),
    "paper P=1e-4": (1e-4, False),
    "normalised P=0.05": (0.05, True),
}


def _poses(plant, ref, times):
    """Per time: the reference's ``(q, qd, qdd)`` and MuJoCo C's ``M_ii`` there."""
    m = mujoco.MjModel.from_xml_path(plant.path)
    d = mujoco.MjData(m)
    n, out = plant.n_joints, []
    full = np.zeros((m.nv, m.nv))
    for t in times:
        r = ref(jnp.float32(t))
        d.qpos[:n] = np.asarray(r.q)
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, full)
        out.append((r, np.diag(full)[:n].copy()))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    cfg = ex.get_config("baxter-exp1")
    plant = cfg.make_plant()
    gains = cfg.gains(plant.n_joints).adaptive
    lam, ks = np.asarray(gains.lam, float), np.asarray(gains.ks, float)
    dt = plant.control_dt
    drive = plants.drive_as_dict(plant.drive)
    K = np.asarray(plant.stiffness, float)
    tau, c = np.asarray(drive["servo_tau"], float), np.asarray(drive["spring_damping"], float)
    net, params, _ = checkpoint.shipped(cfg.controller.network)
    ref = cfg.make_reference(plant)
    times = np.arange(0.0, args.seconds, 0.1)
    poses = _poses(plant, ref, times)
    regressor = jax.jit(lambda r: net.regressor(params.regressor, r.qd, r.q, r.qd, r.qdd))

    radius = {k: [] for k in LAWS}
    own_bound, rate = [], {k: [] for k in LAWS}
    for r, inertia in poses:
        joints = [
            JointLoop(float(i), float(k), float(cj / (2 * np.sqrt(k * i))), float(tj))
            for i, k, cj, tj in zip(inertia, K, c, tau, strict=True)
        ]
        Y = np.asarray(regressor(r), float)
        yy = Y @ Y.T
        own_bound.append(
            [largest_rate([j], dt, lj, kj) for j, lj, kj in zip(joints, lam, ks, strict=True)]
        )
        for name, (P, norm) in LAWS.items():
            G = P * yy / ((1.0 + np.sum(Y**2)) if norm else 1.0)
            radius[name].append(loop_radius(joints, dt, lam, ks, G))
            rate[name].append(np.diag(G))
    own_bound = np.asarray(own_bound)
    # the damping across the spring is not identified by the PD column: the bound at
    # the first pose for other damping ratios
    inertia0 = poses[0][1]
    zeta_scan = {
        str(z): [
            largest_rate([JointLoop(float(i), float(k), z, float(tj))], dt, lj, kj)
            for i, k, tj, lj, kj in zip(inertia0, K, tau, lam, ks, strict=True)
        ]
        for z in ZETAS
    }
    result = {
        "date": datetime.date.today().isoformat(),
        "device": f"{platform.machine()} CPU, {jax.devices()[0].platform}",
        "command": "python studies/law_rate/law_rate.py " + " ".join(argv or sys.argv[1:]),
        "seconds": args.seconds,
        "dt": dt,
        "joints": list(plant.joint_names) if hasattr(plant, "joint_names") else None,
        "own_bound_median": np.median(own_bound, 0).tolist(),
        "own_bound_min": own_bound.min(0).tolist(),
        "fitted_zeta": (c / (2 * np.sqrt(K * inertia0))).tolist(),
        "zeta_scan": zeta_scan,
        "laws": {
            name: {
                "radius_max": float(np.max(radius[name])),
                "unstable_share": float(np.mean(np.asarray(radius[name]) >= 1.0)),
                "rate_median": np.median(np.asarray(rate[name]), 0).tolist(),
                "rate_max": np.max(np.asarray(rate[name]), 0).tolist(),
            }
            for name in LAWS
        },
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "law_rate.json").write_text(json.dumps(result, indent=1))
    lines = [
        f"# Adaptation rates on the calibrated Baxter ({result['date']})",
        "",
        f"`{result['command']}`",
        "",
        f"Each joint's own bound on its rate (1/s; median / min over the reference's poses) "
        f"at Δt = {dt} s:",
        "",
        "| | " + " | ".join(f"j{i}" for i in range(plant.n_joints)) + " |",
        "|---|" + "---|" * plant.n_joints,
        "| bound, median | " + " | ".join(f"{x:.3g}" for x in result["own_bound_median"]) + " |",
        "| bound, min | " + " | ".join(f"{x:.3g}" for x in result["own_bound_min"]) + " |",
    ]
    for name, v in result["laws"].items():
        lines.append(
            f"| {name}: rate, max | " + " | ".join(f"{x:.3g}" for x in v["rate_max"]) + " |"
        )
    lines += [
        "",
        "The coupled loop (G = P Y Yᵀ of the network along the reference):",
        "",
        "| law | spectral radius, max | share of poses unstable |",
        "|---|---|---|",
    ]
    for name, v in result["laws"].items():
        lines.append(f"| {name} | {v['radius_max']:.4f} | {100 * v['unstable_share']:.0f} % |")
    lines += [
        "",
        "Each joint's bound at the first pose for other damping ratios across the spring "
        "(the fit's: " + " ".join(f"{z:.2f}" for z in result["fitted_zeta"]) + "):",
        "",
        "| ζ | " + " | ".join(f"j{i}" for i in range(plant.n_joints)) + " |",
        "|---|" + "---|" * plant.n_joints,
    ]
    for z, b in zeta_scan.items():
        lines.append(f"| {z} | " + " | ".join(f"{x:.3g}" for x in b) + " |")
    lines += ["", f"{result['wall_s']} s."]
    (args.out / "README.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
