"""Soak run: baxter-exp2 for many minutes of simulated time, plain law against robust laws.

The scenario's schedule (payload at 25 s, adaptation and collection at 50 s, a
regressor update every 25 s) continued to ``--minutes``, with sensor noise, once
per adaptation law (the paper's; σ-modification; projection). Reports the error
per window and ‖â‖ at the end of each window, from the block log.

    python benchmarks/soak.py --minutes 10

Writes ``results/soak/soak.json`` and ``soak.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jax  # noqa: E402
import numpy as np  # noqa: E402

from nacjax.experiments import batch_inputs, get_config, program  # noqa: E402

LAWS = {
    "paper": {"modifications": ""},
    "sigma": {"modifications": "sigma", "sigma": 0.05},
    "projection": {"modifications": "projection", "radius": 2.0},
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--noise", type=float, default=1e-4, help="sensor noise std on q, rad")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "soak")
    args = ap.parse_args(argv)
    duration = round(args.minutes * 60 / 25) * 25.0
    out = {
        "minutes": duration / 60,
        "noise_q": args.noise,
        "laws": {},
        "device": jax.devices()[0].device_kind,
    }
    for name, ov in LAWS.items():
        cfg = get_config("baxter-exp2", {"duration_s": duration, "noise_q": args.noise, **ov})
        plant, _, fn = program(cfg, log="blocks")
        inputs, schedule = batch_inputs([cfg])
        t0 = time.perf_counter()
        _, blocks, updates = fn(inputs, schedule)
        blocks = jax.tree_util.tree_map(np.asarray, blocks)
        wall = time.perf_counter() - t0
        t_end = (np.arange(blocks.e_sq.shape[1]) + 1) * cfg.block_s
        windows = cfg.windows()
        frob = [
            float(np.sqrt(blocks.e_sq[0, (t_end > a) & (t_end <= b)].sum())) for a, b in windows
        ]
        a_norm = [float(blocks.a_norm[0, np.searchsorted(t_end, b) - 1]) for _, b in windows]
        out["laws"][name] = {
            "frobenius": frob,
            "a_norm": a_norm,
            "finite": bool(blocks.finite.all()),
            "updates_accepted": int(np.asarray(updates["accepted"]).sum()),
            "wall_s": wall,
        }
        out["windows"] = windows
        print(name, f"{wall:.0f} s", [round(x, 2) for x in frob], flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "soak.json").write_text(json.dumps(out, indent=1))
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    mid = [0.5 * (a + b) for a, b in out["windows"]]
    for name, r in out["laws"].items():
        ax1.plot(mid, r["frobenius"], "o-", ms=3, label=name)
        ax2.plot(mid, r["a_norm"], "o-", ms=3, label=name)
    ax1.set_ylabel("Frobenius per 25 s (rad)")
    ax2.set_ylabel("‖â‖")
    ax2.set_xlabel("time (s)")
    ax1.legend(fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    fig.suptitle(f"baxter-exp2 soak, {out['minutes']:g} min, noise {args.noise} rad", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out / "soak.png", dpi=120)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
