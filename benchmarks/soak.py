"""Soak run: an hour of ``baxter-soak`` (exp2 with a payload that changes every 5 min,
sensor noise, a regressor update every 25 s) once per adaptation law.

Laws: the paper's plain gradient law, σ-modification (σ = 0.05, the scenario's
default) and projection onto a ball of radius 1 (‖â‖ starts at 0.79). Each law's
run is ``nacjax experiment baxter-soak`` into ``OUT/<law>/``; a law whose results
are already there with the same config is not run again, so an interrupted soak
continues where it stopped. Then ``OUT/soak.json`` (each law's headline numbers;
the per-window error, ‖â‖ and regressor weight norm are in ``OUT/<law>/metrics.json``)
and ``OUT/soak.png``.

    python benchmarks/soak.py                 # 60 simulated minutes per law
    python benchmarks/soak.py --minutes 10 --out /tmp/soak
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from nacjax.bench.timing import device_name
from nacjax.experiments import get_config, run_experiment
from nacjax.plotting import soak_figure
from nacjax.scenario.fields import config_dict
from nacjax.storage import write_json

ROOT = Path(__file__).resolve().parents[1]

LAWS = {
    "paper": {"modifications": "", "sigma": 0.0},
    "sigma": {"modifications": "sigma", "sigma": 0.05},
    "projection": {"modifications": "projection", "sigma": 0.0, "radius": 1.0},
}


def _done(folder: Path, config) -> dict | None:
    """The law's metrics if ``folder`` holds a finished run of exactly ``config``."""
    try:
        saved = json.loads((folder / "config.json").read_text())["config"]
        metrics = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError, KeyError):
        return None
    return metrics if saved == config_dict(config) else None


def _headline(m: dict) -> dict:
    """The numbers of the table in docs/reliability.md (every window is in ``<law>/metrics.json``)."""
    f, a, r = (np.asarray(m[k]) for k in ("frobenius", "a_norm", "regressor_norm"))
    return {
        "frobenius_median": float(np.median(f)),
        "frobenius_max": float(f.max()),
        "frobenius_last": float(f[-1]),
        "a_norm_start_max_end": [float(a[0]), float(a.max()), float(a[-1])],
        "regressor_norm_start_end": [float(r[0]), float(r[-1])],
        "updates": {k: m["updates"][k] for k in ("run", "accepted")},
        "diverged": m["diverged"],
        "wall_s": m["wall_s"],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="simulated minutes per law")
    ap.add_argument("--laws", nargs="+", choices=sorted(LAWS), default=list(LAWS))
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "soak")
    args = ap.parse_args(argv)
    duration = round(args.minutes * 60 / 25) * 25.0
    summary = {
        "date": time.strftime("%Y-%m-%d"),
        "device": device_name(),
        "command": " ".join(["python benchmarks/soak.py", *(argv or sys.argv[1:])]),
        "laws": {},
    }
    runs = {}
    for name in args.laws:
        overrides = {"duration_s": duration, **LAWS[name]}
        config = get_config("baxter-soak", overrides)
        metrics = _done(args.out / name, config)
        if metrics is None:
            print(f"{name}: {duration / 60:g} simulated minutes", flush=True)
            metrics = run_experiment("baxter-soak", args.out / name, overrides).metrics
        else:
            print(f"{name}: already in {args.out / name}", flush=True)
        runs[name] = metrics
        summary["laws"][name] = _headline(metrics)
        f = metrics["frobenius"]
        print(f"  error per window {f[0]:.2f} … {f[-1]:.2f} (max {max(f):.2f}) rad", flush=True)
    write_json(args.out / "soak.json", summary)
    soak_figure(
        args.out / "soak.png",
        runs,
        f"baxter-soak: {duration / 60:g} min, payload changes every "
        f"{config.plant.payload_change_s / 60:g} min, noise {config.plant.noise_q:g} rad",
    )
    print(f"results in {args.out}/")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
