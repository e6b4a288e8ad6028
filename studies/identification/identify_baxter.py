"""``nacjax identify`` on Baxter with the calibrated drive: a log made by the plant with
known parameters other than the shipped ones (and sensor noise), fitted from the shipped
values; how close each parameter comes back, and the time per iteration.

    python studies/identification/identify_baxter.py --out studies/identification/records/DATE-DEVICE-identify-baxter

Writes ``OUT/summary.json`` (true, start, found and relative error per parameter) next to
the command's own ``identified.json``, ``report.json`` and ``fit.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from nacjax import plants
from nacjax.identification import IdentifyConfig, identify, params, record_log
from nacjax.storage import machine
from nacjax.training.excitation import SinusoidExcitation, sinusoid_commands

# the truth: the shipped drive's servo 1.5x slower, its losses 0.7x, 0.5 kg in the gripper
SERVO, LOSSES, PAYLOAD = 1.5, 0.7, 0.5


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="log length")
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    plant = plants.baxter(drive="rethink")
    d = plant.drive
    truth_drive = d.replace(
        servo_tau=d.servo_tau * SERVO, losses=d.losses.replace(viscous=d.losses.viscous * LOSSES)
    )
    truth = plants.nominal(
        plant,
        payload_mass=PAYLOAD,
        payload_time=0.0,
        noise_std_q=1e-3,
        noise_std_qd=1e-2,
        drive=truth_drive,
    )
    n = int(round(args.seconds / plant.control_dt))
    excitation = SinusoidExcitation(n_traj=1, n_samples=n, freq_range=(0.2, 1.5), seed=5)
    cmd = sinusoid_commands(np.asarray(plant.joint_range), plant.control_dt, excitation)[0]
    t0 = time.perf_counter()
    log = record_log(plant, truth, cmd, key=jax.random.PRNGKey(2))
    record_s = time.perf_counter() - t0
    names = ["servo_tau", "viscous", "payload_kg"]
    report = identify(
        log,
        plant,
        names,
        args.out,
        IdentifyConfig(iterations=args.iterations),
        force=True,
        source="studies/identification/identify_baxter.py (simulated)",
    )
    true = params.as_json(params.read(plant, truth, names), plant.n_joints)
    rel = {
        k: (np.abs(np.asarray(report["final"][k]) - np.asarray(true[k])) / np.abs(true[k])).tolist()
        for k in names
    }
    summary = {
        "command": "python studies/identification/identify_baxter.py "
        + " ".join(argv or sys.argv[1:]),
        "date": time.strftime("%Y-%m-%d"),
        "machine": machine(),
        "device": str(jax.devices()[0].device_kind),
        "jax": jax.__version__,
        "log_seconds": args.seconds,
        "noise": {"q_rad": 1e-3, "qd_rad_s": 1e-2},
        "true": true,
        "start": report["initial"],
        "found": report["final"],
        "relative_error": rel,
        "max_relative_error": float(max(np.max(v) for v in rel.values())),
        "fit": report["fit"],
        "iterations": len(report["loss"]) - 1,
        "first_iteration_s": report["first_iteration_s"],
        "s_per_iteration": report["s_per_iteration"],
        "record_s": record_s,
        "wall_s": report["wall_s"],
    }
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(json.dumps({k: summary[k] for k in ("max_relative_error", "fit", "s_per_iteration")}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
